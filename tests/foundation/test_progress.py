"""Stage lines on stderr: a slow stage is announced and timed, a quick one prints nothing; plan
--json keeps its stdout the report while the corridor's stage lines go to stderr; -q silences them."""

import json
import threading

from click.testing import CliRunner

from groundplanner.cli import main
from groundplanner.progress import Stages


def test_a_stage_is_shown_only_once_it_runs_long():
    lines: list[str] = []
    s = Stages(lines.append, after_s=60.0)
    with s.stage("quick"):
        pass
    assert lines == []
    s = Stages(lines.append, after_s=0.0)
    shown = threading.Event()
    s.echo = lambda m: (lines.append(m), shown.set())
    with s.stage("slow"):
        assert shown.wait(30), "the stage line never came"   # a condition, not a sleep
    assert lines[0] == "  slow ..." and lines[1].startswith("  slow: ") and lines[1].endswith(" s")
    off = Stages(lines.append, after_s=0.0, enabled=False)
    with off.stage("never"):
        pass
    assert len(lines) == 2


def test_plan_json_keeps_stderr_progress_and_quiet_drops_it(tmp_path):
    # the corridor planner reports its stages (blocks, QCP, time search) as they end
    r = CliRunner().invoke(main, ["plan", "--mission", "wu2025-corridor", "--slots", "20", "--no-check", "--json",
                                  "--out", str(tmp_path / "a")])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["planner"] == "corridor"
    assert "corridor: QCP" in r.stderr, "no progress on stderr with --json"
    r = CliRunner().invoke(main, ["-q", "plan", "--no-check", "--json", "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["planner"] == "zones" and r.stderr == ""


def test_a_failed_stage_prints_no_time():
    lines: list[str] = []
    shown = threading.Event()
    s = Stages(lambda m: (lines.append(m), shown.set()), after_s=0.0)
    try:
        with s.stage("reading"):
            assert shown.wait(30), "the stage line never came"
            raise ValueError("bad")
    except ValueError:
        pass
    assert lines == ["  reading ..."]  # the error's own message follows, not a time
