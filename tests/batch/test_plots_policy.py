"""The batch's --plots policy: which orders get plan.png and mission.html, and write_outputs
without pictures never leaves an earlier plan's pictures beside a new report."""

import json

import pytest

from groundplanner.batch import BatchOptions
from groundplanner.errors import InputError
from groundplanner.pipeline import OUTPUT_FILES, PICTURE_FILES, plan_scenario, write_outputs
from groundplanner.scenario import load_mission


def test_policy_draws_the_orders_an_operator_opens():
    nogo, every, none = BatchOptions(), BatchOptions(plots="all"), BatchOptions(plots="none")
    assert nogo.plots == "nogo"  # the default
    assert nogo.draws("NO-GO") and not nogo.draws("GO") and not nogo.draws(None)
    assert every.draws("GO") and every.draws("NO-GO") and every.draws(None)
    assert not any(none.draws(v) for v in ("GO", "NO-GO", None))
    # a resumed batch re-plans when the policy changes (its folders would hold other files)
    assert len({o.key() for o in (nogo, every, none)}) == 3
    with pytest.raises(InputError, match="plots must be one of none, nogo, all"):
        BatchOptions(plots="some")


def test_write_outputs_without_plots_drops_an_earlier_plans_pictures(tmp_path):
    res = plan_scenario(load_mission("li2022-urban"), check=False)
    out = tmp_path / "out"
    paths = write_outputs(res, out)
    assert sorted(p.name for p in paths) == sorted(OUTPUT_FILES)
    (out / "notes.txt").write_text("mine")  # a user's own file stays
    paths = write_outputs(res, out, plots=False)
    assert sorted(p.name for p in paths) == sorted(set(OUTPUT_FILES) - set(PICTURE_FILES))
    assert sorted(p.name for p in out.iterdir()) == sorted([p.name for p in paths] + ["notes.txt"])
    assert json.loads((out / "report.json").read_text())["planner"] == "zones"


def test_an_order_without_a_plan_is_no_go_never_an_empty_verdict(tmp_path):
    from groundplanner.batch import read_orders
    from groundplanner.batch.worker import no_route_row
    from groundplanner.errors import InfeasibleError

    table = tmp_path / "o.csv"
    table.write_text("id,pickup_x_m,pickup_y_m,dropoff_x_m,dropoff_y_m\nx1,0,730,2200,0\n")
    (job,) = read_orders([table], load_mission("li2022-urban")).jobs
    row = no_route_row(job, InfeasibleError("goal walled in"))
    assert row["status"] == "no-route" and row["verdict"] == "NO-GO"
    assert row["reason"] == "no route: goal walled in"
