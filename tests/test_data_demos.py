"""Minari demonstrations: the dataset loads with minari, names its provenance, and replays.

Plans come from the hover stand-in expert (slung.data.testing.hover_expert) so these tests do
not wait for the planner; test_data_planner.py flies real plans.
"""

from __future__ import annotations

import minari
import numpy as np
import pytest

from slung.closedloop.replan_options import ReplanOptions
from slung.data import DatasetError, solve_dataset
from slung.data.cli import main as cli_main
from slung.data.demos import make_demos, make_env, replay
from slung.errors import ValidationError

HOVER = "slung.data.testing:hover_expert"
COUNT = 3


@pytest.fixture
def solutions(tmp_path):
    out = tmp_path / "sols"
    solve_dataset("forest-3uav", out, count=COUNT + 1, expert=HOVER, options={"t_final": 1.0},
                  progress=False, workers=1)
    return out


def _demos(solutions, **kwargs):
    kwargs.setdefault("backend", "analytic")
    return make_demos("forest-3uav", count=COUNT, solutions=solutions, progress=False, **kwargs)


def test_minari_dataset_loads_and_names_its_provenance(solutions):
    summary = _demos(solutions)
    assert summary.episodes == COUNT and summary.dataset_id == "slung/forest-3uav-track-analytic-train-v0"
    dataset = minari.load_dataset(summary.dataset_id)
    assert dataset.total_episodes == COUNT and dataset.total_steps == summary.steps
    assert dataset.spec.env_spec.id == "slung/Track-v0"
    meta = dataset.storage.metadata["slung"]
    assert (meta["env_id"], meta["suite"], meta["split"], meta["task"]) == ("slung/Track-v0", "forest-3uav", "train", "track")
    assert meta["expert"] == "plan" and meta["env_kwargs"]["expert"] == "plan"
    assert "cascade PID" in meta["expert_description"] and meta["solver_expert"] == HOVER
    episodes = list(dataset.iterate_episodes())
    for ep in episodes:
        assert ep.observations.shape == (len(ep.actions) + 1, *dataset.observation_space.shape)
        assert ep.observations.dtype == np.float32 and dataset.action_space.contains(ep.actions[0])
        assert ep.truncations[-1] or ep.terminations[-1]
        assert len(ep.infos["t"]) == len(ep.actions) + 1
    metas = list(dataset.storage.get_episode_metadata(range(COUNT)))
    assert [m["suite_index"] for m in metas] == list(range(COUNT))
    assert all(m["planner_status"] == "solved" for m in metas)
    # Minari's own way back to the environment works (episode 0's scenario and plan)
    env = dataset.recover_environment()
    obs, _ = env.reset(seed=int(metas[0]["seed"]))
    np.testing.assert_allclose(obs, episodes[0].observations[0], atol=1e-6)
    env.close()


def test_analytic_replay_is_deterministic(solutions):
    summary = _demos(solutions)
    results = replay(summary.dataset_id)
    assert len(results) == COUNT
    for r in results:
        assert r["max_obs_error"] <= 1e-6 and r["max_reward_error"] <= 1e-6 and r["same_endings"] == 1.0


def test_mujoco_demos_replay(solutions):
    summary = _demos(solutions, backend="mujoco", action="setpoint")
    assert summary.dataset_id == "slung/forest-3uav-track-mujoco-train-v0"
    results = replay(summary.dataset_id, episodes=[0])
    assert results[0]["max_obs_error"] <= 1e-6 and results[0]["same_endings"] == 1.0


def test_reach_task_and_overwrite(solutions):
    # one episode each: a reach episode lasts the task's full time limit
    first = make_demos("forest-3uav", count=1, solutions=solutions, task="reach", backend="analytic",
                       progress=False)
    assert minari.load_dataset(first.dataset_id).spec.env_spec.id == "slung/Reach-v0"
    with pytest.raises(DatasetError, match="exists"):
        make_demos("forest-3uav", count=1, solutions=solutions, task="reach", backend="analytic", progress=False)
    again = make_demos("forest-3uav", start=1, count=1, solutions=solutions, task="reach", backend="analytic",
                       progress=False, overwrite=True)
    dataset = minari.load_dataset(again.dataset_id)
    assert dataset.total_episodes == 1
    assert next(iter(dataset.storage.get_episode_metadata([0])))["suite_index"] == 1


def test_requested_records_must_be_solved_first(solutions):
    with pytest.raises(DatasetError, match="requested records"):
        make_demos("forest-3uav", count=COUNT + 5, solutions=solutions, backend="analytic", progress=False)
    with pytest.raises(DatasetError, match="forest-3uav / train"):
        make_demos("forest-3uav", split="val", count=1, solutions=solutions, backend="analytic", progress=False)


def test_cli_demos_solves_then_flies(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the default solutions folder is out/datasets/<suite>-<split>
    rc = cli_main(["demos", "forest-2uav", "--count", "2", "--backend", "analytic", "--solver-expert", HOVER,
                   "--option", "t_final=1.0", "--workers", "1", "--no-progress"])
    assert rc == 0
    assert "2 episodes" in capsys.readouterr().out
    assert (tmp_path / "out" / "datasets" / "forest-2uav-train" / "manifest.json").exists()
    assert minari.load_dataset("slung/forest-2uav-track-analytic-train-v0").total_episodes == 2


def test_a_relative_minari_path_works(solutions, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MINARI_DATASETS_PATH", "rel/minari")
    summary = make_demos("forest-3uav", count=1, solutions=solutions, progress=False, backend="analytic")
    assert summary.episodes == 1 and (tmp_path / "rel" / "minari").is_dir()


def test_cli_demos_fly_the_replanner_and_say_so(solutions, tmp_path, capsys):
    # one re-plan per episode (at t = 0.5 s of the 1 s hover plans): a tiny, fast run
    rc = cli_main(["demos", "forest-3uav", "--count", "2", "--backend", "analytic", "--solutions", str(solutions),
                   "--expert", "replan", "--replan-option", "delay=0.05", "--replan-option", "period=0.5",
                   "--dataset-id", "slung/replan-demos-v0", "--no-progress"])
    assert rc == 0 and "2 episodes" in capsys.readouterr().out
    dataset = minari.load_dataset("slung/replan-demos-v0")
    meta = dataset.storage.metadata["slung"]
    assert meta["expert"] == "replan" and "Replanner" in meta["expert_description"]
    assert meta["env_kwargs"] == {"backend": "analytic", "action": "force", "expert": "replan",
                                  "replan_options": {"delay": 0.05, "period": 0.5}}
    # in full: the defaults recorded beside the options given
    assert meta["replan_options"]["delay"] == 0.05 and meta["replan_options"]["time_limit"] == ReplanOptions().time_limit
    # the recorded actions are the re-planner's: the dataset's own environment flies them again
    env = dataset.recover_environment()
    assert env.unwrapped.episodes.expert_kind == "replan"
    episode = next(iter(dataset.iterate_episodes([0])))
    seed = int(next(iter(dataset.storage.get_episode_metadata([0])))["seed"])
    env.reset(seed=seed)
    for t in range(27):  # to t = 0.52 s, past the re-plan
        action = env.unwrapped.expert_action()
        if t < 25:  # before it: deterministic
            np.testing.assert_allclose(action, episode.actions[t], atol=1e-6)
        env.step(episode.actions[t])
    assert [r.t for r in env.unwrapped.episodes.replanners.replanners[0].log] == pytest.approx([0.5])
    env.close()
    plan_env = make_env("track", dataset.storage.data_path.parent / "slung" / "scenario-00000.toml",
                        dataset.storage.data_path.parent / "slung" / "plan-00000.npz", "analytic", "force")
    plan_env.reset(seed=seed)
    assert np.abs(plan_env.unwrapped.expert_action() - episode.actions[0]).max() > 1e-3  # not the PID's
    plan_env.close()
    with pytest.raises(ValidationError, match="expert"):
        make_demos("forest-3uav", count=1, solutions=solutions, backend="analytic", action="setpoint",
                   expert="replan", progress=False)
    with pytest.raises(ValidationError, match="replan_options.dely"):
        make_demos("forest-3uav", count=1, solutions=solutions, backend="analytic", expert="replan",
                   replan_options={"dely": 0.05}, progress=False)
