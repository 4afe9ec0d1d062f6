"""``slung evaluate tracking``: episode metrics, the harness and the CLI end to end.

Plans come from the hover stand-in expert so that nothing waits for the planner."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from slung.cli import main as slung_main
from slung.data import solve_dataset
from slung.envs import DISTURBANCES
from slung.learn.tracking import evaluate as te

HOVER = "slung.data.testing:hover_expert"


@pytest.fixture(scope="module")
def solutions(tmp_path_factory):
    out = tmp_path_factory.mktemp("eval") / "forest-3uav-test"
    solve_dataset("forest-3uav", out, split="test", count=3, expert=HOVER, options={"t_final": 1.0},
                  progress=False, workers=1)
    return out


def _trace(goal, swing, terminated=False, termination=""):
    n = len(goal)
    return {"tracking_error": [0.1] * n, "swing_deg": list(swing), "payload_error": list(goal),
            "t": [0.02 * (k + 1) for k in range(n)], "terminated": [terminated], "truncated": [not terminated],
            "termination": [termination], "collision": [""]}


def test_metrics_of_a_trace():
    goal = [0.3] * 50 + [0.04] * 100  # settles after 1.0 s, stays
    swing = [1.0] * 40 + [5.0] + [2.0] * 109
    r = te._result("x", "s", 0, 0, _trace(goal, swing), t_final=1.5, dt=0.02, tol=0.05, settle=1.0, wall=0.0)
    assert r.delivered and r.success and not r.contact
    assert r.rmse == pytest.approx(0.1) and r.peak_swing == 5.0 and r.residual_swing == 2.0
    assert r.time_to_deliver == pytest.approx(1.0) and r.final_error == pytest.approx(0.04)
    never = te._result("x", "s", 0, 0, _trace([0.3] * 149 + [0.01], swing), 1.5, 0.02, 0.05, 1.0, 0.0)
    assert not never.delivered and math.isnan(never.time_to_deliver)
    hit = te._result("x", "s", 0, 0, _trace(goal, swing, True, "collision"), 1.5, 0.02, 0.05, 1.0, 0.0)
    assert hit.contact and not hit.success and not hit.delivered


def test_expert_flies_held_out_cases_repeatably(solutions):
    from slung.learn.tracking.evaluate_cli import cases_from_solutions

    cases = cases_from_solutions(solutions, "forest-3uav", "test", 2)
    assert [i for i, _, _ in cases] == [0, 1]
    expert = te.expert_controller("analytic")
    options = {**DISTURBANCES, "hold": 1.0}
    runs = te.evaluate([expert], cases, [0, 1], options, progress=False)
    again = te.evaluate([expert], cases, [0, 1], options, progress=False)
    assert [r.rmse for r in runs] == [r.rmse for r in again]  # same seeds, same disturbances
    assert len({round(r.rmse, 9) for r in runs}) == len(runs)  # other seeds, other disturbances
    calm = te.evaluate([expert], cases[:1], [0], {"hold": 1.0}, progress=False)[0]
    assert calm.success and calm.rmse < runs[0].rmse
    for r in runs:  # the peak is the larger of the in-flight and the hold maxima, and it says when
        assert r.peak_swing == max(r.flight_swing, r.residual_swing)
        assert (r.peak_swing_at > 0) == (r.residual_swing > r.flight_swing)
    summary = te.summarise(runs)["expert"]
    assert summary["peak_on_arrival_rate"] == np.mean([0 < r.peak_swing_at <= 1.0 for r in runs])
    assert "flight swing" in te.table({"expert": summary})
    with pytest.raises(Exception, match="solutions"):
        cases_from_solutions(solutions, "forest-3uav", "train", 2)


def test_cli_end_to_end(solutions, tmp_path, capsys):
    out = tmp_path / "res"
    argv = ["evaluate", "tracking", "--suite", "forest-3uav", "--split", "test", "--solutions", str(solutions),
            "--count", "3", "--seeds", "1", "--backend", "analytic", "--hold", "1.0", "--disturbances", "none",
            "--json", str(out / "t.json"), "--plots", str(out), "--no-progress"]
    assert slung_main(argv) == 0
    text = capsys.readouterr().out
    assert "| expert | 3 |" in text
    data = json.loads((out / "t.json").read_text())
    assert len(data["rows"]) == 3 and data["meta"]["scenarios"] == [0, 1, 2]
    assert data["summary"]["expert"]["success_rate"] == 1.0  # hovering in calm air is delivered
    assert (out / "tracking_boxes.png").stat().st_size > 1000
    assert slung_main(["evaluate", "tracking", "--report", str(out / "t.json")]) == 0
    assert "| expert | 3 |" in capsys.readouterr().out
    assert slung_main(argv[:6] + ["--solutions", str(tmp_path / "missing"), "--no-progress"]) == 2
    # an ablation: one disturbance of the preset switched off, recorded with the results
    ablation = argv[:-7] + ["--disturbances", "default", "--option", "wind_gust=0", "--json", str(out / "a.json"),
                            "--no-progress"]
    assert slung_main(ablation) == 0
    options = json.loads((out / "a.json").read_text())["meta"]["options"]
    assert options["wind_gust"] == 0 and options["cable_length_error"] == DISTURBANCES["cable_length_error"]
    assert slung_main(ablation + ["--option", "no_such_option=1"]) == 2


def test_cli_flies_the_replanner_and_records_its_replans(solutions, tmp_path, capsys):
    out = tmp_path / "replan.json"
    argv = ["evaluate", "tracking", "--suite", "forest-3uav", "--split", "test", "--solutions", str(solutions),
            "--count", "1", "--seeds", "1", "--backend", "analytic", "--hold", "1.0", "--disturbances", "none",
            "--controller", "replan", "--no-expert", "--json", str(out), "--no-progress"]
    assert slung_main(argv) == 0
    assert "| replan | 1 |" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert [r["controller"] for r in data["rows"]] == ["replan"]
    (episode,) = data["meta"]["replans"]
    assert episode["scenario"] == "forest-3uav/test/0" and len(episode["t"]) >= 1
    stats = data["meta"]["replan_statistics"]
    assert stats["replans"] == len(episode["t"])
    assert stats["cut_rate"] == sum(s == "time_limit" for s in episode["status"]) / len(episode["t"])
    assert data["meta"]["safety"]["replan"]["held_to_the_end"] == 0


def test_the_safety_totals_count_the_episodes_held_to_the_end():
    """An episode whose last fallback never ended (no re-plan took the team on) is counted."""
    from slung.closedloop.contingency import Engagement

    def episode(*engagements):
        return {"safety": {"fallback_engagements": len(engagements)}, "engagements": list(engagements)}

    ended, held = Engagement(1.0, 0.0, "brake", until=2.0), Engagement(3.0, 0.0, "brake")
    controller = te.Controller("replan", lambda *a: None, lambda *a: None,
                               meta={"replans": [episode(), episode(ended), episode(ended, held)]})
    assert te.safety_totals(controller) == {"fallback_engagements": 3, "held_to_the_end": 1}
