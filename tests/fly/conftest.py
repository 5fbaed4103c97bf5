import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "link"))


@pytest.fixture(scope="session")
def planned(tmp_path_factory):
    """The bundled default planned once: (scenario, mission.plan path, report.json path)."""
    from groundplanner.formats import write_mission
    from groundplanner.pipeline import plan_scenario
    from groundplanner.scenario import load_mission

    scenario = load_mission("li2022-urban")
    res = plan_scenario(scenario)
    out = tmp_path_factory.mktemp("plan")
    write_mission(res.mission, out / "mission.plan")
    (out / "report.json").write_text(json.dumps(res.report), encoding="utf-8")
    return scenario, out / "mission.plan", out / "report.json"
