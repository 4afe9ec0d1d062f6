"""DAgger with the re-planner as the expert (slung.learn.tracking.dagger), on a tiny budget.

Plans come from the hover stand-in expert and the expert is the re-planner's tracker and
integral term without re-plans (``replan=False``), so no NLP is built; episodes are cut to a
fraction of a second. The labelling machinery is the same as with re-plans.
"""

from __future__ import annotations

import json

import minari
import numpy as np
import pytest

from slung.data import solve_dataset
from slung.data.testing import replan_ready_options
from slung.learn.tracking import dagger
from slung.learn.tracking.dagger import DaggerConfig, LabelJob, read_iteration, run_dagger
from slung.learn.tracking.policy import TrackingPolicy

HOVER = "slung.data.testing:hover_expert"


@pytest.fixture(scope="module")
def solutions(tmp_path_factory):
    out = tmp_path_factory.mktemp("dagger") / "sols"
    solve_dataset("forest-3uav", out, count=2, expert=HOVER, progress=False, workers=1,
                  options={"t_final": 1.0, "plan_options": replan_ready_options()})
    return str(out)


def _config(solutions, **kwargs):
    base = {"count": 2, "seeds": 1, "iterations": 2, "backend": "analytic", "replan_options": {"replan": False},
            "env_options": {"time_limit": 0.3}, "max_epochs": 2, "patience": 2,
            "net": {"net_arch": [16, 16]}}
    return DaggerConfig(solutions, **{**base, **kwargs})


def test_two_iterations_aggregate_labels_and_write_minari(solutions, tmp_path):
    config = _config(solutions)
    report = run_dagger(config, tmp_path / "run", backend="serial", minari_prefix="slung/dagger-test", log=lambda *_: None)
    assert [c["iteration"] for c in report.curve] == [0, 1, 2]  # 2 students + the last one flown
    assert report.curve[0]["flown_by"] == "expert (re-planner)" and report.curve[0]["student_share"] == 0.0
    assert report.curve[1]["flown_by"] == "student" and report.curve[1]["student_share"] == 1.0
    # aggregation: every iteration's labels are kept; the students see all labels so far
    labels = [c["labels"] for c in report.curve]
    assert [c["aggregated_labels"] for c in report.curve] == list(np.cumsum(labels))
    assert isinstance(report.policy, TrackingPolicy) and report.policy.algo == "dagger"
    assert report.policy.env_kwargs["action"] == "residual-tracker"
    assert report.policy.card["curves"]["iteration"] == [0, 1, 2]
    # labels: iteration 0 flies the expert (label = flown action); later the student flies and
    # the expert's label is recorded beside its action
    first = read_iteration(tmp_path / "run" / "iter-00")
    for rec in first:
        np.testing.assert_array_equal(rec["expert_action"], rec["action"])
        assert rec["obs"].shape[0] == rec["action"].shape[0] + 1 and rec["agent_obs"].shape[1] == 3
    second = read_iteration(tmp_path / "run" / "iter-01")
    for rec in second:
        np.testing.assert_array_equal(rec["student_action"], rec["action"])
        assert rec["student"].endswith("iter-00/policy.pt")
        student = TrackingPolicy.load(rec["student"])
        np.testing.assert_allclose(student.action(rec["obs"][:-1]), rec["student_action"], atol=1e-6)
    # the Minari round trip: observations, flown, expert and student actions, and who labelled them
    dataset = minari.load_dataset("slung/dagger-test-iter01-v0")
    meta = dataset.storage.metadata["slung"]
    assert meta["expert"] == "replan" and "Replanner" in meta["labeller"] and meta["iteration"] == 1
    assert meta["replan_options"]["replan"] is False
    for ep, rec in zip(dataset.iterate_episodes(), second, strict=True):
        T = len(rec["action"])
        np.testing.assert_allclose(ep.observations, rec["obs"], atol=1e-6)
        np.testing.assert_allclose(ep.actions, rec["action"], atol=1e-6)
        np.testing.assert_allclose(ep.infos["expert_action"][:T], rec["expert_action"], atol=1e-6)
        np.testing.assert_allclose(ep.infos["student_action"][:T], rec["student_action"], atol=1e-6)
        assert np.all(ep.infos["expert_flew"][:T] == 0.0)
    obs, act, _, epi = dagger.load_minari(["slung/dagger-test-iter00-v0", "slung/dagger-test-iter01-v0"])
    obs2, act2, _, _ = dagger.aggregate(first + second, multiagent=False)
    np.testing.assert_allclose(obs, obs2)
    np.testing.assert_allclose(act, act2)
    assert len(np.unique(epi)) == 4


def test_resume_labels_only_what_is_missing(solutions, tmp_path):
    config = _config(solutions, iterations=1, final_rollouts=False)
    out = tmp_path / "run"
    run_dagger(config, out, backend="serial", log=lambda *_: None)
    directory = out / "iter-00"
    labels = json.loads((directory / "labels.json").read_text())
    before = read_iteration(directory)
    # an interrupted run: the last shard lost from the list, a half-written leftover, no policy yet
    (directory / "summary.json").unlink()
    (directory / "policy.pt").unlink()
    kept = labels["shards"][:-1] if len(labels["shards"]) > 1 else []
    (directory / "labels.json").write_text(json.dumps({"shards": kept}))
    (directory / "shard-00099.h5").write_bytes(b"half")
    calls = []
    original = LabelJob.run_index

    def counting(self, index):
        calls.append(index)
        return original(self, index)

    LabelJob.run_index = counting
    try:
        report = run_dagger(config, out, backend="serial", log=lambda *_: None)
    finally:
        LabelJob.run_index = original
    missing = {i for s in labels["shards"] for i in s["indices"]} - {i for s in kept for i in s["indices"]}
    assert sorted(calls) == sorted(missing) and calls
    assert not (directory / "shard-00099.h5").exists()
    after = read_iteration(directory)
    assert [r["index"] for r in after] == [r["index"] for r in before]
    for a, b in zip(before, after, strict=True):  # the same seeds give the same roll-outs
        np.testing.assert_allclose(a["expert_action"], b["expert_action"])
    assert (directory / "policy.pt").exists() and report.policy is not None
    # a finished run resumed is not flown again
    LabelJob.run_index = lambda self, index: pytest.fail("relabelled a finished iteration")
    try:
        run_dagger(config, out, backend="serial", log=lambda *_: None)
    finally:
        LabelJob.run_index = original
    with pytest.raises(Exception, match="other count"):
        run_dagger(_config(solutions, iterations=1, count=1), out, backend="serial", log=lambda *_: None)


def test_multiagent_student_acts_per_uav(solutions, tmp_path):
    config = _config(solutions, iterations=1, multiagent=True)
    report = run_dagger(config, tmp_path / "run", backend="serial", log=lambda *_: None)
    policy = report.policy
    assert policy.multiagent and policy.act_size == 3 and policy.obs_size == 63
    rec = read_iteration(tmp_path / "run" / "iter-01")[0]
    np.testing.assert_allclose(policy.action(rec["agent_obs"][0]).reshape(-1), rec["student_action"][0], atol=1e-6)
    # the per-UAV student flies the PettingZoo env the evaluation uses
    from slung.learn.tracking.evaluate import fly, policy_controller

    sols = dagger._solutions(solutions)
    result = fly(policy_controller("ma", policy, "analytic"), sols.scenario(0), sols.plan(0), 0, {"time_limit": 0.3})
    assert result.steps == 15


def test_process_pool_labels_like_the_serial_loop(solutions, tmp_path):
    config = _config(solutions, iterations=1, final_rollouts=False)
    job = LabelJob(config.solutions, dagger.cases(config, 0), 0, 1.0, None, "analytic", config.action, False,
                   tuple(sorted(config.options().items())), tuple(sorted(config.replan_options.items())))
    dagger.label_iteration(job, tmp_path / "serial", backend="serial", progress=False)
    dagger.label_iteration(job, tmp_path / "pool", backend="process", workers=2, progress=False)
    for a, b in zip(read_iteration(tmp_path / "serial"), read_iteration(tmp_path / "pool"), strict=True):
        np.testing.assert_allclose(a["expert_action"], b["expert_action"])
        np.testing.assert_allclose(a["obs"], b["obs"])


def test_ray_labels_like_the_serial_loop(solutions, tmp_path):
    pytest.importorskip("ray", reason="Ray is the optional 'distributed' extra: pip install 'slung[distributed]'")
    config = _config(solutions, count=1, iterations=1, final_rollouts=False)
    job = LabelJob(config.solutions, dagger.cases(config, 0), 0, 1.0, None, "analytic", config.action, False,
                   tuple(sorted(config.options().items())), tuple(sorted(config.replan_options.items())))
    dagger.label_iteration(job, tmp_path / "serial", backend="serial", progress=False)
    dagger.label_iteration(job, tmp_path / "ray", backend="ray", workers=1, progress=False)
    for a, b in zip(read_iteration(tmp_path / "serial"), read_iteration(tmp_path / "ray"), strict=True):
        np.testing.assert_allclose(a["expert_action"], b["expert_action"])


def test_cli_trains_writes_the_card_and_resumes(solutions, tmp_path, capsys):
    from slung.cli import main

    argv = ["train", "dagger", "--solutions", solutions, "--count", "1", "--iterations", "1", "--sim", "analytic",
            "--replan-option", "replan=false", "--option", "time_limit=0.3", "--max-epochs", "2", "--net", "16,16",
            "--run", str(tmp_path / "run"), "--out", str(tmp_path / "student.pt"), "--backend", "serial",
            "--no-progress"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "| iteration | flown by |" in out and "dagger-curve.png" in out
    card = (tmp_path / "student.md").read_text()
    assert "DAgger with the re-planner" in card and "slung train dagger" in card
    assert (tmp_path / "run" / "dagger-curve.png").stat().st_size > 0
    policy = TrackingPolicy.load(tmp_path / "student.pt")
    assert policy.card["data"]["iterations"] == 1 and policy.card["curves"]["iteration"] == [0, 1]
    assert main(argv) == 0  # resumed: nothing flown again, the same student
    assert "iteration 1: student flew 1 episodes" in capsys.readouterr().out
