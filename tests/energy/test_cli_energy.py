"""`groundplanner energy` through click's CliRunner (the real CLI group)."""

import json

import pytest
from click.testing import CliRunner

from groundplanner.cli import main


def test_energy_li2022_png(tmp_path):
    out = tmp_path / "x.png"
    r = CliRunner().invoke(main, ["energy", "--vehicle", "li2022-evtol", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "max-range airspeed" in r.output and "14.9" in r.output
    assert "544." in r.output                 # eq. (2) hover power at 0 m
    assert not list(tmp_path.glob(".*"))      # no temp file left behind


def test_energy_li2022_default_path():
    """The brief's literal command line, writing to /tmp/x.png."""
    r = CliRunner().invoke(main, ["energy", "--vehicle", "li2022-evtol", "-o", "/tmp/x.png"])
    assert r.exit_code == 0, r.output


@pytest.mark.parametrize("vehicle", ["wu2025-multirotor", "wu2025-fitted"])
def test_energy_json_wind_payload(vehicle, tmp_path):
    r = CliRunner().invoke(main, ["energy", "--vehicle", vehicle, "--payload-kg", "0.5", "--wind", "3,-4",
                                  "--json", "-o", str(tmp_path / "c.svg")])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["model"]["payload_kg"] == 0.5
    f = d["figures"]
    assert set(f) == {"still air", "headwind", "tailwind"}
    assert f["headwind"]["headwind_mps"] == pytest.approx(5.0)
    assert f["headwind"]["max_range_energy_per_m_j"] > f["still air"]["max_range_energy_per_m_j"] \
        > f["tailwind"]["max_range_energy_per_m_j"]
    assert (tmp_path / "c.svg").exists()


@pytest.mark.parametrize("args,msg", [
    (["--vehicle", "nope"], "unknown vehicle"),
    (["--wind", "3"], "--wind"),
    (["--payload-kg", "-1"], "payload"),
    (["-o", "curves.txt"], "suffix"),
    (["--altitude-m", "20000"], "altitude"),
])
def test_energy_bad_input_exit_2(args, msg, tmp_path):
    r = CliRunner().invoke(main, ["energy", *args])
    assert r.exit_code == 2, r.output
    assert msg in r.output
