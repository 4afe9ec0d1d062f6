"""Learned warm starts: NLP layout against the planner, model output shapes, model files,
training, and the evaluation harness end to end on 3 scenarios.

Everything runs on a coarse planner setup (N = 5, explicit Euler) so that building and
solving stay fast; the layout arithmetic is the same for any N and integrator.
"""

from __future__ import annotations

import dataclasses
import json

import casadi as ca
import numpy as np
import pytest
import torch

import slung
from slung.errors import SlungError, ValidationError
from slung.families import Suite
from slung.learn.warmstart import evaluate as ev
from slung.learn.warmstart.layout import Layout
from slung.learn.warmstart.model import WarmStartModel, train_warmstart
from slung.learn.warmstart.neighbour import neighbour_guess
from slung.learn.warmstart.targets import (
    layout_for,
    plan_items,
    setup_from_options,
    targets_from_items,
)
from slung.learn.warmstart.training import FitConfig
from slung.planner import ProblemShape, get_planner

torch.set_num_threads(1)
NODES, INTEGRATOR = 5, "euler"
COARSE = {"verify": False}  # coarse plans to learn from cheaply: they do not fly, so they are not verified


@pytest.fixture(scope="module")
def suite() -> Suite:
    return Suite.load("forest-3uav")


@pytest.fixture(scope="module")
def trained(suite) -> WarmStartModel:
    """A model trained (briefly) on 6 coarse expert solutions of the train split."""
    plans = [slung.plan(suite.scenario("train", i), nodes=NODES, integrator=INTEGRATOR, options=COARSE)
             for i in range(6)]
    solved = [p for p in plans if p.success]
    assert len(solved) >= 4, [p.message for p in plans]
    setup = setup_from_options(solved[0].options)
    targets, layout = targets_from_items(plan_items(solved), setup)
    model, report = train_warmstart(targets, layout, setup, progress=False,
                                    trajectory_fit=FitConfig(max_epochs=20, patience=5),
                                    triple_fit=FitConfig(max_epochs=5, batch_size=256, patience=2),
                                    hidden=32, rank=8)
    assert report.n_train + report.n_val == len(solved)
    return model


def test_layout_matches_planner_sizes_and_sparsity():
    shape = ProblemShape(3, 2, 10, NODES, "dual", INTEGRATOR)
    planner = get_planner(shape)
    lay = Layout.of(planner, n_obstacles=5)
    assert lay.w_fixed == planner.layout.w.multipliers.start and lay.per_triple == planner.per_triple == 16
    assert lay.nw(2) == planner.nw and lay.ng(2) == planner.g.numel()
    assert lay.g_per_triple == 5  # OBCA clearance (1), equality (3), norm (1)
    jac = ca.jacobian(planner.g, planner.nlp["x"]).sparsity()
    rows, cols = np.array(jac.get_triplet())
    fixed, tri = lay.g_indices(2)
    assert len(fixed) + tri.size == planner.g.numel()
    for k in range(NODES - 1):
        for o in range(2):
            for i in range(3):
                z0 = planner.triple_index(k + 1, o, i)
                used = cols[np.isin(rows, tri[k, o, i])]
                x_node = planner.layout.w.states.indices(k + 1)
                assert set(used) <= set(range(z0, z0 + lay.per_triple)) | set(x_node)
                assert set(range(z0, z0 + lay.per_triple)) & set(used)
    assert set(cols[np.isin(rows, fixed)]) <= set(range(planner.layout.w.multipliers.start))  # fixed rows never touch z


def test_split_assemble_round_trip(rng):
    lay = Layout.for_problem(3, NODES, 10, 5, INTEGRATOR)
    kept = [4, 1, 2]
    x, lam_x, lam_g = rng.normal(size=lay.nw(3)), rng.normal(size=lay.nw(3)), rng.normal(size=lay.ng(3))
    canon = lay.split(x, lam_g, lam_x, kept)
    assert canon.x_tri.shape == (NODES - 1, 5, 3, 16) and canon.lam_g_tri.shape[-1] == lay.g_per_triple
    assert not canon.kept[0] and not canon.kept[3] and np.all(canon.x_tri[:, [0, 3]] == 0)
    out = lay.assemble(canon, kept)
    np.testing.assert_array_equal(out["x"], x)
    np.testing.assert_array_equal(out["lam_x"], lam_x)
    np.testing.assert_array_equal(out["lam_g"], lam_g)
    with pytest.raises(ValidationError, match="lam_g"):
        lay.split(x, lam_g[:-1], lam_x, kept)
    with pytest.raises(ValidationError, match="kept_obstacles"):
        lay.assemble(canon, [0, 0])


def test_model_output_has_the_planners_shapes(trained, suite):
    scenario = suite.scenario("test", 0)
    guess = trained.guess(scenario)
    lay = trained.layout
    assert guess["states"].shape == (NODES + 1, lay.nx) and guess["controls"].shape == (NODES, lay.nu)
    kept = guess["kept_obstacles"]
    shape = ProblemShape(3, len(kept), lay.rows, NODES, "dual", INTEGRATOR)
    planner = get_planner(shape)
    assert guess["x"].shape == (planner.nw,) and guess["lam_x"].shape == (planner.nw,)
    assert guess["lam_g"].shape == (planner.g.numel(),)
    np.testing.assert_allclose(guess["states"][0, :lay.nq], scenario.start.q())
    primal = trained.guess(scenario, duals=False)
    assert set(primal) == {"t_final", "states", "controls"}
    nn = neighbour_guess(trained, scenario)
    assert nn["states"].shape == guess["states"].shape
    plan = slung.plan(scenario, initial_guess=guess, **trained.planner_kwargs())
    assert plan.stats["warm_start"]  # the planner took it as a full primal-dual point


def test_save_load_round_trip(trained, suite, tmp_path):
    path = trained.save(tmp_path / "m.pt")
    back = WarmStartModel.load(path)
    scenario = suite.scenario("test", 1)
    a, b = trained.guess(scenario), back.guess(scenario)
    np.testing.assert_allclose(a["x"], b["x"], rtol=2e-2, atol=2e-2)  # float16 weights on disk
    assert back.layout == trained.layout and back.setup == trained.setup


def test_corrupt_and_mismatched_model_files(trained, tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"this is not a torch file")
    with pytest.raises(SlungError, match="not a readable warm-start model"):
        WarmStartModel.load(bad)
    good = trained.save(tmp_path / "good.pt")
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(good.read_bytes()[:2000])
    with pytest.raises(SlungError, match="truncated.pt"):
        WarmStartModel.load(truncated)
    raw, mid = good.read_bytes(), len(good.read_bytes()) // 2
    flipped = tmp_path / "flipped.pt"
    flipped.write_bytes(raw[:mid] + bytes(b ^ 0xFF for b in raw[mid:mid + 64]) + raw[mid + 64:])
    with pytest.raises(SlungError, match="fails its CRC"):
        WarmStartModel.load(flipped)
    foreign = tmp_path / "foreign.pt"
    torch.save({"format": "something-else"}, foreign)
    with pytest.raises(SlungError, match="not a slung warm-start model"):
        WarmStartModel.load(foreign)
    blob = torch.load(good, weights_only=True)
    blob["layout"]["w_fixed"] += 3  # networks no longer fit the layout
    wrong = tmp_path / "wrong.pt"
    torch.save(blob, wrong)
    with pytest.raises(SlungError, match="inconsistent"):
        WarmStartModel.load(wrong)
    with pytest.raises(SlungError, match="no such"):
        WarmStartModel.load(tmp_path / "missing.pt")
    with pytest.raises(ValidationError, match="n = 3"):
        trained.guess(Suite.load("forest-2uav").scenario("test", 0))
    # same family, but the planner's NLP has changed since training: say what changed
    stale = dataclasses.replace(trained, layout=dataclasses.replace(trained.layout, g_fixed=trained.layout.g_fixed + 7))
    with pytest.raises(ValidationError, match=r"model\.layout.*g_fixed .* -> .*retrain"):
        stale.guess(Suite.load("forest-3uav").scenario("test", 0))


def test_policies_load_resolves_paths_and_names(trained, tmp_path):
    from slung import policies

    path = trained.save(tmp_path / "x.pt")
    assert isinstance(policies.load(path), WarmStartModel)
    with pytest.raises(SlungError, match="no policy named"):
        policies.load("warmstart-no-such-suite")


def test_evaluation_of_three_scenarios_end_to_end(trained, suite, tmp_path):
    scenarios = [(i, suite.scenario("test", i)) for i in range(3)]
    rows = ev.evaluate(trained, scenarios, time_limit=30.0, progress=False, do_prewarm=False)
    methods = {r.method for r in rows}
    assert {"cold", "nearest", "learned-primal", "learned-primal-dual"} <= methods
    assert len([r for r in rows if r.method == "cold"]) == 3
    for r in rows:
        assert r.wall_s >= r.solve_s >= 0 and r.iterations >= 0
        assert (np.isnan(r.t_gap) and not r.success) or r.t_gap >= -1e-12
    summary = ev.summarise(rows)
    assert "vs_cold" in summary["learned-primal-dual"]
    text = ev.table(summary)
    assert "learned-primal-dual" in text and "cold" in text
    doc = json.loads(ev.write_json(tmp_path / "ev.json", rows, summary, {"test": True}).read_text())
    assert len(doc["rows"]) == len(rows) and "bars" in doc
    assert doc["summary"]["learned-primal-dual"]["ipopt"]["warm_start_init_point"] == "yes"
    # the barrier target is recorded for the predicted starts, and a cold start never gets it
    # (from the default guess it lands in far slower plans: see evaluate._PREDICTED)
    assert doc["summary"]["learned-primal-dual"]["ipopt"]["mu_target"] > 0
    assert "mu_target" not in doc["summary"]["cold"]["ipopt"]
    png = ev.plot_cdfs(tmp_path / "cdf.png", rows)
    assert png.stat().st_size > 1000


def test_layout_of_refuses_the_distance_model():
    from types import SimpleNamespace

    planner = SimpleNamespace(shape=ProblemShape(3, 1, 10, NODES, "distance", INTEGRATOR), stages=1)
    with pytest.raises(ValidationError, match="dual"):
        Layout.of(planner, 5)


def test_layout_for_uses_suite_obstacles(trained, suite):
    assert layout_for(suite.scenario("test", 2), trained.setup) == trained.layout


def _row(scenario: int, method: str, iterations: int, wall: float, t_final: float) -> ev.Row:
    return ev.Row(scenario, method, "solved", True, iterations, 0.0, wall, wall, t_final, 0.0, True, False)


def test_summary_bars_from_hand_made_rows():
    # cold: 90 iterations, 9 s; learned: 30 iterations, 3 s, t_N 2 % faster on one scenario and
    # 0.5 % slower on the other two -> ratios 3x, absolute median 0.5 %, signed median +0.5 %
    rows = []
    for k, (t_cold, t_learned) in enumerate([(5.0, 4.9), (5.0, 5.025), (4.0, 4.02)]):
        rows += [_row(k, "cold", 90, 9.0, t_cold), _row(k, "learned-primal-dual", 30, 3.0, t_learned)]
    summary = ev.summarise(rows)
    vs = summary["learned-primal-dual"]["vs_cold"]
    assert vs["iterations_ratio"] == pytest.approx(3.0) and vs["wall_ratio"] == pytest.approx(3.0)
    assert vs["median_t_final_rel_diff"] == pytest.approx(0.005)
    assert vs["median_t_final_signed_rel_diff"] == pytest.approx(0.005)
    assert vs["t_final_faster_than_cold_rate"] == pytest.approx(1 / 3)
    b = ev.bars(summary)
    assert all(b[k]["ok"] for k in b), b
    rows[3] = _row(1, "learned-primal-dual", 31, 3.0, 5.2)  # 4 % slower: absolute median 2 %
    b = ev.bars(ev.summarise(rows))
    assert not b["median_t_final_within_1pct"]["ok"] and b["median_iterations_3x_fewer"]["ok"]


def test_resume_keeps_only_whole_scenarios_of_the_same_run(tmp_path):
    methods = ["cold", "learned-primal-dual"]
    meta = {"model": "m.pt", "suite": "forest-3uav", "split": "test", "methods": methods,
            "time_limit_s": 60.0, "planner": {"nodes": 5, "options": {"sides": 8}}}
    rows = [_row(0, "cold", 90, 9.0, 5.0), _row(0, "learned-primal-dual", 30, 3.0, 5.0),
            _row(1, "cold", 80, 8.0, 4.0),  # scenario 1 was cut off between its methods
            _row(7, "cold", 70, 7.0, 4.0), _row(7, "learned-primal-dual", 20, 2.0, 4.0)]
    path = ev.write_json(tmp_path / "partial.json", rows, ev.summarise(rows), {**meta, "partial": True})
    kept = ev.resumable_rows(path, meta, range(0, 5))
    assert [(r.scenario, r.method) for r in kept] == [(0, "cold"), (0, "learned-primal-dual")]
    with pytest.raises(SlungError, match="differs in time_limit_s, planner"):
        ev.resumable_rows(path, {**meta, "time_limit_s": 30.0, "planner": {"nodes": 6}}, range(5))


def test_library_clearance_sees_a_cable_through_an_obstacle(suite):
    from slung.learn.warmstart.library import clearance

    sc = suite.scenario("test", 0)
    ob = sc.obstacles[0]
    guess = slung.planner.straight_line_guess(sc, NODES)
    states = np.repeat(guess["states"][None], 2, axis=0)
    far = 10.0 + max(abs(o.center[0]) for o in sc.obstacles)
    states[0, 1:-1, 0] = far  # every interior node far to the side: everything is clear
    states[1, 1:-1, :2] = ob.center  # the payload on the obstacle's axis
    room = clearance(sc, states)
    assert room[0] > 5.0
    assert room[1] == pytest.approx(-ob.radius, abs=1e-9)


def test_library_guess_shapes_selection_and_duals(trained, suite):
    from slung.learn.warmstart import library

    scenario = suite.scenario("test", 2)
    row, room = library.select(trained, scenario)
    assert 0 <= row < len(trained.bank["residual"])
    primal, states = library.candidates(trained, scenario)
    assert room == pytest.approx(library.clearance(scenario, states)[row])
    guess = library.library_guess(trained, scenario)
    planner = get_planner(ProblemShape(3, len(guess["kept_obstacles"]), trained.layout.rows, NODES, "dual",
                                       INTEGRATOR))
    assert guess["x"].shape == (planner.nw,) and guess["lam_g"].shape == (planner.g.numel(),)
    np.testing.assert_allclose(guess["states"][-1, : trained.layout.nq], scenario.goal.q())
    # the chosen row's stored multipliers come back from the compressed bank (rank >= rows: exact
    # up to float16)
    G = trained.layout.g_fixed
    lam_g, lam_x = library.library_duals(trained, row)
    assert lam_g.shape == (G,) and lam_x.shape == (trained.layout.w_fixed,)
    plan = slung.plan(scenario, initial_guess=guess, **trained.planner_kwargs())
    assert plan.stats["warm_start"]


def test_dual_bank_round_trip_and_old_models(trained, suite):
    from slung.learn.warmstart.library import dual_bank, library_guess

    rng = np.random.default_rng(0)
    duals = rng.normal(size=(7, 40)) * 3.0
    bank = dual_bank(duals, rank=16)
    back = bank["dual_mean"].double().numpy() + bank["dual_coef"].double().numpy() @ bank["dual_basis"].double().numpy()
    np.testing.assert_allclose(back, duals, atol=1e-2)  # float16 basis
    old = dataclasses.replace(trained, bank={k: v for k, v in trained.bank.items() if not k.startswith("dual_")})
    with pytest.raises(SlungError, match="retrain"):
        library_guess(old, suite.scenario("test", 0))
    assert set(library_guess(old, suite.scenario("test", 0), duals=False)) == {"t_final", "states", "controls"}


def test_cli_evaluation_writes_json_and_the_card(trained, tmp_path, capsys):
    from slung.cli import main

    path = trained.save(tmp_path / "ws.pt")
    out = tmp_path / "ev.json"
    code = main(["evaluate", "warmstart", "--model", str(path), "--suite", "forest-3uav", "--split", "test",
                 "--count", "1", "--methods", "cold,library-primal-dual", "--no-verify", "--no-progress",
                 "--time-limit", "30", "--json", str(out), "--card"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "bar library-primal-dual median_iterations_3x_fewer" in printed
    doc = json.loads(out.read_text())
    assert {r["method"] for r in doc["rows"]} == {"cold", "library-primal-dual"}
    assert set(doc["bars"]) == set(ev.BAR_METHODS)
    card = path.with_suffix(".md").read_text()
    assert "| library-primal-dual | 1 |" in card and "Measured with `slung" in card
    assert WarmStartModel.load(path).card["metrics_markdown"] in card
    # an earlier (maybe partial) JSON into the card, without solving
    path.with_suffix(".md").unlink()
    assert main(["evaluate", "warmstart", "--report", str(out), "--model", str(path), "--card"]) == 0
    assert "| cold | 1 |" in path.with_suffix(".md").read_text()
    # an interrupted run resumed: scenario 0 is kept as it was, only scenario 1 is solved
    first = [r for r in doc["rows"] if r["scenario"] == 0]
    argv = ["evaluate", "warmstart", "--model", str(path), "--suite", "forest-3uav", "--split", "test",
            "--methods", "cold,library-primal-dual", "--no-verify", "--no-progress", "--time-limit", "30",
            "--json", str(out)]
    assert main([*argv, "--count", "2", "--resume"]) == 0
    resumed = json.loads(out.read_text())
    assert [r for r in resumed["rows"] if r["scenario"] == 0] == first
    assert sorted({r["scenario"] for r in resumed["rows"]}) == [0, 1]
    assert resumed["meta"]["resumed_scenarios"] == 1 and "partial" not in resumed["meta"]
    # ... but not into a run of other methods
    assert main([*argv[:-5], "--methods", "cold", "--no-verify", "--json", str(out), "--resume"]) == 2
    assert "differs in methods" in capsys.readouterr().err


def test_augmented_training_keeps_images_of_validation_scenarios_out(suite):
    """With symmetric images, the split stays by scenario and the library holds solutions only."""
    plans = [slung.plan(suite.scenario("train", i), nodes=NODES, integrator=INTEGRATOR, options=COARSE)
             for i in range(4)]
    solved = [p for p in plans if p.success]
    assert len(solved) == 4, [p.message for p in plans]
    setup = setup_from_options(solved[0].options)
    targets, layout = targets_from_items(plan_items(solved), setup, augment=True)
    assert len(targets.global_x) == 4 * 6
    model, report = train_warmstart(targets, layout, setup, progress=False, val_fraction=0.25,
                                    trajectory_fit=FitConfig(max_epochs=2, patience=1),
                                    triple_fit=FitConfig(max_epochs=1, batch_size=256, patience=1),
                                    hidden=16, rank=4)
    assert (report.n_train, report.n_val) == (3, 1)
    assert model.card["trajectory_rows"] == 3 * 6  # the validation scenario's 5 images are held out too
    assert len(model.bank["scenario_ids"]) == 4
    assert sorted(model.bank["scenario_ids"].tolist()) == sorted(targets.scenario_ids[targets.originals].tolist())
