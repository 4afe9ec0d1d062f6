"""Solution datasets with the real expert: slung.plan + slung.verify on forest-3uav problems.

Small problems (N = 10 intervals) keep this to seconds per solve; the records must carry what
the real planner returns (multipliers for warm starts, solver statistics, verify figures).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from slung.cli import main as slung_main
from slung.data import load_solutions, solve_dataset
from slung.data.expert import DEFAULT_EXPERT, JobSpec, solve_task
from slung.data.records import STATUSES
from slung.errors import ValidationError
from slung.families import Suite
from slung.model.system import control_size, state_size

NODES = 10
COUNT = 3


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """``slung dataset solve forest-3uav --count 3 --workers 2 --nodes 10`` through the front door."""
    out = tmp_path_factory.mktemp("real") / "forest-3uav"
    summary = out.parent / "summary.json"
    rc = slung_main(["dataset", "solve", "forest-3uav", "--split", "train", "--count", str(COUNT),
                     "--workers", "2", "--nodes", str(NODES), "--time-limit", "60",
                     "--out", str(out), "--no-progress", "--json", str(summary)])
    assert rc == 0
    return out, json.loads(summary.read_text())


def test_real_expert_records(solved):
    out, summary = solved
    assert summary["produced"] == COUNT and sum(summary["statuses"].values()) == COUNT
    assert set(summary["statuses"]) <= set(STATUSES) and summary["rate_per_min"] > 0
    sols = load_solutions(out)
    suite = Suite.load("forest-3uav")
    assert sols.index.tolist() == list(range(COUNT))
    assert sols.scenario(1) == suite.scenario("train", 1)
    assert sols.manifest["job"]["expert"] == DEFAULT_EXPERT
    nx, nu = state_size(3), control_size(3)
    assert sols.states.shape == (COUNT, NODES + 1, nx) and sols.controls.shape == (COUNT, NODES, nu)
    options = [json.loads(o) for o in sols["plan/options"]]
    assert all(o["nodes"] == NODES and o["collision"] == "dual" for o in options)
    solved_mask = sols.status == "solved"
    assert solved_mask.any(), f"no forest-3uav problem solved: {sols.status_counts()}"
    assert np.all(sols.t_final[solved_mask] > 0)
    # multipliers for warm starts and solver statistics are stored as the planner returned them
    mult = sols.multipliers()
    assert {"x", "lam_g", "lam_x", "obca_lambda", "obca_mu", "kept_obstacles"} <= set(mult)
    assert np.all(np.isfinite(sols["stats/iterations"][solved_mask]))
    # verify figures: one value and one verdict per check of slung.verify's report
    figures = [k for k in sols.keys() if k.startswith("verify/") and k.endswith("_ok")]
    assert figures and "verify/ok" in sols.keys()
    assert all(m == "" for m in sols["verify/message"][solved_mask])


@pytest.mark.slow
def test_real_expert_is_deterministic(solved):
    """A record solved again in this process equals the stored one (same problem, same solver)."""
    out, _ = solved
    sols = load_solutions(out)
    spec = JobSpec("forest-3uav", "train", options={"nodes": NODES}, time_limit=60.0)
    record = solve_task(spec, 0)
    assert record["status"] == sols.status[0]
    np.testing.assert_allclose(record["plan/states"], sols.states[0], rtol=0, atol=1e-9)


def test_unknown_planner_option_fails_before_solving(tmp_path):
    with pytest.raises(ValidationError, match="options.no_such"):
        solve_dataset("forest-3uav", tmp_path / "d", count=1, options={"no_such": 1}, progress=False)
    assert not (tmp_path / "d" / "manifest.json").exists()


def test_time_limit_stops_the_real_solver():
    """The per-problem time limit reaches IPOPT: a too short limit is a kept time_limit record."""
    spec = JobSpec("forest-3uav", "train", options={"nodes": NODES}, time_limit=0.05)
    record = solve_task(spec, 2)
    assert record["status"] == "time_limit" and not record["success"]
    assert record["stats/solve_time_s"] < 5.0


@pytest.mark.slow
def test_ray_matches_process_pool_with_the_real_planner(solved, tmp_path):
    pytest.importorskip("ray", reason="Ray is the optional 'distributed' extra")
    out, _ = solved
    summary = solve_dataset("forest-3uav", tmp_path / "ray", count=COUNT, workers=2, backend="ray",
                            options={"nodes": NODES}, time_limit=60.0, progress=False)
    assert summary.produced == COUNT
    pool, ray = load_solutions(out), load_solutions(tmp_path / "ray")
    assert pool.global_index.tolist() == ray.global_index.tolist()
    assert pool.status.tolist() == ray.status.tolist()
    np.testing.assert_allclose(ray.t_final, pool.t_final, rtol=0, atol=1e-9)


def test_real_plans_fly_as_minari_demos(solved):
    """Real plans flown by the expert controller replay exactly (analytic backend)."""
    import minari

    from slung.data.demos import make_demos, replay

    out, _ = solved
    summary = make_demos("forest-3uav", count=COUNT, solutions=out, backend="analytic", progress=False)
    dataset = minari.load_dataset(summary.dataset_id)
    solved_count = int(np.sum(load_solutions(out).status == "solved"))
    assert dataset.total_episodes == solved_count == summary.episodes
    assert all(r["max_obs_error"] <= 1e-6 and r["same_endings"] == 1.0 for r in replay(summary.dataset_id))
