"""Shared inputs of the map page tests: the default mission planned once, and a 10,000-building city."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from groundplanner.cli import main

DATA_RE = re.compile(r'<script type="application/json" id="gp-data">(.*?)</script>', re.S)


def page_json(path: Path) -> dict:
    """The data a page draws, read back from its HTML."""
    m = DATA_RE.search(Path(path).read_text(encoding="utf-8"))
    assert m, "no embedded data in the page"
    return json.loads(m.group(1))


@pytest.fixture(scope="session")
def planned(tmp_path_factory) -> Path:
    """`groundplanner plan` of the bundled default into a folder (its output contract)."""
    out = tmp_path_factory.mktemp("map") / "out"
    r = CliRunner().invoke(main, ["plan", "--out", str(out)])
    assert r.exit_code == 0, r.output
    return out


@pytest.fixture(scope="session")
def city_scenario():
    """The default mission's scenario with a synthetic 10,000-building city in its frame."""
    from groundplanner.planners.zones.synthetic import synthetic_city
    from groundplanner.scenario import load_mission
    from groundplanner.scenario.model import Building

    polys, hts, area = synthetic_city(10_000)
    base = load_mission("li2022-urban")
    b = tuple(Building(id=f"way/{k}", footprint=p, height_m=float(h), index=k)
              for k, (p, h) in enumerate(zip(polys, hts)))
    return dataclasses.replace(base, name="city-10000", buildings=b, flight_area=area)
