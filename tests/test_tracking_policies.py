"""Learned tracking policies: the file format, behaviour cloning (centralised and per UAV from
a PettingZoo replay), PPO on the Gymnasium env and on the PettingZoo env, and the commands.

Demonstrations fly the hover stand-in plans of slung.data.testing (no planner) in the analytic
backend; PPO runs a few hundred steps of 0.5 s episodes. Everything single-threaded.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from slung import policies
from slung.cli import main as slung_main
from slung.data import load_solutions, solve_dataset
from slung.data.demos import make_demos
from slung.errors import SlungError, ValidationError
from slung.learn.tracking.bc import ReplayError, load_demos, replay_per_agent, train_bc
from slung.learn.tracking.card import write_tracking_card
from slung.learn.tracking.policy import FORMAT, FORMAT_VERSION, TrackingPolicy, build_policy
from slung.learn.tracking.rl import PPOConfig, check_init, train_ppo

torch.set_num_threads(1)
HOVER = "slung.data.testing:hover_expert"
DATASET = "slung/forest-3uav-track-analytic-train-v0"
TINY_PPO = PPOConfig(steps=256, n_envs=2, n_steps=64, batch_size=64, n_epochs=2, stats_steps=60, critic_warmup=128,
                     eval_every=128, eval_episodes=1)


@pytest.fixture
def solutions(tmp_path):
    out = tmp_path / "sols"
    solve_dataset("forest-3uav", out, count=3, expert=HOVER, options={"t_final": 1.0}, progress=False, workers=1)
    return out


@pytest.fixture
def demos(solutions):
    """A 3-episode setpoint-mode Minari dataset (plan 1 s + hold 5 s: 300 steps each)."""
    make_demos("forest-3uav", count=3, solutions=solutions, backend="analytic", action="setpoint", progress=False)
    return DATASET


@pytest.fixture
def scenario_files(solutions, tmp_path):
    sols = load_solutions(solutions)
    scenario, plan = tmp_path / "scenario.toml", tmp_path / "plan.npz"
    sols.scenario(0).save(scenario)
    sols.plan(0).save(plan)
    return {"scenario": str(scenario), "plan": str(plan), "backend": "analytic", "time_limit": 0.5}


def _policy(obs=20, act=6, multiagent=False, sde=False) -> TrackingPolicy:
    net = {"net_arch": [16, 16], "use_sde": sde}
    policy = build_policy(obs, act, net)
    policy.features_extractor.fit(np.random.default_rng(0).normal(2.0, 3.0, (50, obs)))
    return TrackingPolicy(policy, "bc", multiagent, {"task": "track", "backend": "analytic", "action": "setpoint"},
                          net, {"seed": 3, "curves": {"epoch": [1, 2], "val_mse": [0.5, 0.25]}})


# ---- file format --------------------------------------------------------------------------------
@pytest.mark.parametrize("sde", [False, True])
def test_save_load_round_trip_gives_identical_predictions(tmp_path, sde):
    tp = _policy(sde=sde)
    obs = np.random.default_rng(1).normal(0.0, 5.0, (7, 20)).astype(np.float32)
    path = tp.save(tmp_path / "p.pt")
    back = policies.load(path)
    assert isinstance(back, TrackingPolicy) and (back.algo, back.multiagent) == ("bc", False)
    assert back.env_kwargs == tp.env_kwargs and back.card["curves"] == tp.card["curves"]
    np.testing.assert_array_equal(back.action(obs), tp.action(obs))
    one = back.action(obs[0])
    assert one.shape == (6,) and one.dtype == np.float32 and np.all(np.abs(one) <= 1.0)
    assert back.action(obs, deterministic=False).shape == (7, 6)
    card = write_tracking_card(back, path)
    assert "seed 3" in card.read_text() and (tmp_path / "p-curves.png").exists()
    assert not list(tmp_path.glob("*.tmp"))  # atomic write left nothing behind


def test_the_card_says_where_a_student_flies_unlike_its_training(tmp_path):
    tp = _policy()
    tp.card["deployed_with"] = {"residual_scale": {"trained": 0.25, "flown": 0.125}}
    tp.env_kwargs["residual_scale"] = 0.125
    text = write_tracking_card(tp, tp.save(tmp_path / "p.pt"), plot=False).read_text()
    assert "flown with `residual_scale` = 0.125 where it was trained with 0.25" in text
    assert '"residual_scale": 0.125' in text  # the env it acts in


@pytest.mark.parametrize("activation", ["tanh", "relu", "elu"])
def test_the_numpy_forward_pass_is_torchs_action_and_follows_weight_updates(activation):
    """The deterministic action runs in numpy (torch's overhead is most of a batch-1 call); it
    equals torch's to float32 rounding, and a write to the weights (an optimiser step) is seen
    at the next call, not a stale copy."""
    net = {"net_arch": [16, 16], "activation": activation}
    policy = build_policy(20, 6, net)
    policy.features_extractor.fit(np.random.default_rng(0).normal(2.0, 3.0, (50, 20)))
    tp = TrackingPolicy(policy, "bc", False, {"task": "track"}, net)
    obs = np.random.default_rng(1).normal(0.0, 5.0, (9, 20)).astype(np.float32)

    def torch_action():
        with torch.no_grad():
            return np.clip(policy._predict(torch.as_tensor(obs), deterministic=True).numpy(), -1.0, 1.0)

    np.testing.assert_allclose(tp.action(obs), torch_action(), atol=1e-5)
    assert tp._forward is not None  # the numpy path was taken
    for rows in (3, 7):  # batches padded by a row of zeros (a slow path of OpenBLAS otherwise)
        np.testing.assert_allclose(tp.action(obs[:rows]), torch_action()[:rows], atol=1e-5)
    with torch.no_grad():
        policy.action_net.bias.add_(0.3)  # in place, as an optimiser writes
    np.testing.assert_allclose(tp.action(obs), torch_action(), atol=1e-5)
    np.testing.assert_allclose(tp.action(obs[0]), torch_action()[0], atol=1e-5)
    tp.numpy_inference = False  # torch itself, to the bit
    np.testing.assert_array_equal(tp.action(obs), torch_action().astype(np.float32))


def test_predict_names_a_bad_observation():
    tp = _policy()
    with pytest.raises(ValidationError, match="obs"):
        tp.action(np.zeros(19))
    with pytest.raises(ValidationError, match="NaN"):
        tp.action(np.full(20, np.nan))


def test_corrupt_truncated_foreign_and_newer_files_are_refused(tmp_path):
    good = _policy().save(tmp_path / "good.pt").read_bytes()
    mid = len(good) // 2  # inside the weights: torch.load alone would read changed numbers
    flipped = good[:mid] + bytes(b ^ 0xFF for b in good[mid:mid + 64]) + good[mid + 64:]
    cases = {"truncated.pt": good[: len(good) // 2], "garbage.pt": b"not a torch file at all", "flipped.pt": flipped}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(SlungError, match="fails its CRC" if name == "flipped.pt" else "corrupt or truncated"):
            TrackingPolicy.load(tmp_path / name)
    blob = torch.load(tmp_path / "good.pt", weights_only=True)
    torch.save({**blob, "format": "something-else"}, tmp_path / "foreign.pt")
    with pytest.raises(SlungError, match="not a slung tracking policy"):
        TrackingPolicy.load(tmp_path / "foreign.pt")
    with pytest.raises(SlungError, match="unknown policy format"):
        policies.load(tmp_path / "foreign.pt")
    torch.save({**blob, "version": FORMAT_VERSION + 1}, tmp_path / "newer.pt")
    with pytest.raises(SlungError, match="version"):
        TrackingPolicy.load(tmp_path / "newer.pt")
    torch.save({**blob, "obs_size": 21}, tmp_path / "inconsistent.pt")
    with pytest.raises(SlungError, match="inconsistent"):
        TrackingPolicy.load(tmp_path / "inconsistent.pt")
    torch.save({k: v for k, v in blob.items() if k != "state"}, tmp_path / "lacking.pt")
    with pytest.raises(SlungError, match="lacks state"):
        TrackingPolicy.load(tmp_path / "lacking.pt")
    assert blob["format"] == FORMAT


# ---- behaviour cloning --------------------------------------------------------------------------
def test_bc_centralised_learns_and_its_policy_flies(demos, scenario_files, tmp_path):
    data = load_demos(demos)
    assert data.obs.shape[0] == data.actions.shape[0] and data.actions.shape[1] == 18
    tp, report = train_bc(data, net={"net_arch": [32, 32]}, max_epochs=8, batch_size=64, seed=1, progress=False)
    curve = tp.card["curves"]["train_mse"]
    assert curve[-1] < 0.5 * curve[0] and np.isfinite(report.val_mse)  # hover demos: tiny actions
    assert tp.env_kwargs["action"] == "setpoint" and not tp.multiagent
    back = policies.load(tp.save(tmp_path / "bc.pt"))
    env = back.make_env(**{k: v for k, v in scenario_files.items() if k != "backend"})
    obs, _ = env.reset(seed=0)
    _, _, terminated, _, _ = env.step(back.action(obs))
    assert back.action(obs).shape == env.action_space.shape and not terminated


def test_bc_multiagent_replays_the_demos_exactly(demos, scenario_files, tmp_path):
    central = load_demos(demos)
    data = load_demos(demos, multiagent=True)
    assert data.source["replay_max_state_error"] <= 1e-6
    assert data.obs.shape[0] == 3 * central.obs.shape[0] and data.actions.shape[1] == 6
    # each UAV's 6 action values are its share of the recorded joint action
    np.testing.assert_array_equal(data.actions[:3].reshape(-1), central.actions[0])
    tp, _ = train_bc(data, net={"net_arch": [32, 32]}, max_epochs=3, batch_size=128, progress=False)
    back = policies.load(tp.save(tmp_path / "bc-ma.pt"))
    assert back.multiagent
    env = back.make_env(**{k: v for k, v in scenario_files.items() if k != "backend"})
    observations, _ = env.reset(seed=0)
    actions = back.act(observations)
    assert set(actions) == set(env.possible_agents) and all(a.shape == (6,) for a in actions.values())
    env.step(actions)


def test_a_replay_that_parts_from_its_recording_is_an_error(demos):
    import minari

    dataset = minari.load_dataset(demos)
    episode = next(iter(dataset.iterate_episodes([0])))
    meta = next(iter(dataset.storage.get_episode_metadata([0])))
    root = __import__("pathlib").Path(dataset.storage.data_path).parent
    with pytest.raises(ReplayError, match="state"):
        replay_per_agent(episode, {**meta, "seed": int(meta["seed"]) + 1}, root, "track", "analytic", "setpoint", {})


# ---- PPO ----------------------------------------------------------------------------------------
def test_ppo_residual_starts_as_the_expert_and_learns(scenario_files, tmp_path):
    from stable_baselines3 import PPO

    from slung.learn.tracking.policy import policy_kwargs
    from slung.learn.tracking.rl import start_policy
    from slung.learn.tracking.rl_envs import make_vec_env

    options = {**scenario_files, "action": "residual"}
    vec = make_vec_env(options, 1, False, seed=0)
    model = PPO("MlpPolicy", vec, policy_kwargs=policy_kwargs({"net_arch": [16]}), device="cpu")
    start_policy(model.policy, None, options, False, TINY_PPO, 0)
    vec.close()
    assert float(model.policy.log_std.detach().mean()) == pytest.approx(-1.5)
    start = TrackingPolicy(model.policy, "ppo", False, {"action": "residual"}, {"net_arch": [16]})
    assert np.all(start.action(np.random.default_rng(0).normal(size=(4, start.obs_size))) == 0.0)

    tp = train_ppo(options, net={"net_arch": [32, 32]}, config=TINY_PPO, seed=2, progress=False)
    assert float(tp.policy.action_net.weight.detach().abs().sum()) > 0  # PPO updated the zeroed layer
    assert tp.card["curves"]["steps"][-1] >= TINY_PPO.steps and "steps/s" in tp.card["speed"]
    # evaluations at 0 (= the expert), after 128 steps and at the end, on the same episode
    evals, expert = tp.card["eval_curves"], tp.card["metrics"]["expert_eval"]
    assert evals["steps"][0] == 0 and len(evals["steps"]) >= 3
    assert evals["return"][0] == pytest.approx(expert["return"]) and expert["rmse"] > 0
    assert tp.env_kwargs["action"] == "residual" and tp.env_kwargs["residual_scale"] > 0
    back = policies.load(tp.save(tmp_path / "ppo.pt"))
    obs = np.random.default_rng(1).normal(size=(5, back.obs_size))
    np.testing.assert_array_equal(back.action(obs), tp.action(obs))
    assert back.action(obs[0]).shape == (18,) and back.algo == "ppo"


def test_ppo_critic_warmup_trains_only_the_value_function(scenario_files):
    from dataclasses import replace

    config = replace(TINY_PPO, steps=128, n_envs=1, critic_warmup=1000, eval_every=0)
    tp = train_ppo({**scenario_files, "action": "residual"}, net={"net_arch": [16]}, config=config, progress=False)
    assert float(tp.policy.action_net.weight.detach().abs().sum()) == 0.0  # still the expert
    assert float(tp.policy.log_std.detach().mean()) == pytest.approx(-1.5)
    assert all(p.requires_grad for p in tp.policy.parameters())  # unfrozen for whoever trains it next


def test_ppo_multiagent_on_the_pettingzoo_env(scenario_files, tmp_path):
    tp = train_ppo({**scenario_files, "action": "residual"}, multiagent=True, net={"net_arch": [32]},
                   config=TINY_PPO, seed=0, progress=False)
    assert tp.multiagent and tp.act_size == 6
    back = policies.load(tp.save(tmp_path / "ppo-ma.pt"))
    env = back.make_env(**{k: v for k, v in scenario_files.items() if k != "backend"})
    observations, _ = env.reset(seed=0)
    assert back.action(np.stack(list(observations.values()))).shape == (3, 6)
    env.step(back.act(observations))


def test_ppo_init_must_fit_the_env():
    bc = _policy(obs=74, act=18)
    check_init(bc, False, "setpoint", 74, 18)
    with pytest.raises(ValidationError, match="init.*action mode"):
        check_init(bc, False, "residual", 74, 18)
    with pytest.raises(ValidationError, match="init.*centralised"):
        check_init(bc, True, "setpoint", 74, 18)
    with pytest.raises(ValidationError, match="init.*sizes"):
        check_init(bc, False, "setpoint", 60, 6)


# ---- commands -----------------------------------------------------------------------------------
def test_train_commands_write_policies_and_cards(demos, scenario_files, tmp_path, capsys):
    bc_out = tmp_path / "bc.pt"
    assert slung_main(["train", "bc", "--demos", demos, "--out", str(bc_out), "--max-epochs", "2",
                       "--net", "16", "--no-progress"]) == 0
    assert "validation action MSE" in capsys.readouterr().out
    assert bc_out.with_suffix(".md").exists() and policies.load(bc_out).algo == "bc"
    ppo_out = tmp_path / "ppo.pt"
    argv = ["train", "ppo", "--scenario", scenario_files["scenario"], "--plan", scenario_files["plan"],
            "--backend", "analytic", "--action", "setpoint", "--steps", "128", "--n-envs", "1", "--n-steps", "64",
            "--batch-size", "64", "--n-epochs", "1", "--option", "time_limit=0.5", "--init", str(bc_out),
            "--out", str(ppo_out), "--no-progress"]
    assert slung_main(argv) == 0
    back = policies.load(ppo_out)
    assert back.algo == "ppo" and "--init" in back.card["command"] and ppo_out.with_suffix(".md").exists()


def test_train_commands_report_bad_input_with_exit_2(scenario_files, tmp_path, capsys):
    assert slung_main(["train", "bc", "--demos", "slung/no-such-dataset-v0", "--out", str(tmp_path / "x.pt")]) == 2
    assert "error: demos" in capsys.readouterr().err
    argv = ["train", "ppo", "--scenario", scenario_files["scenario"], "--plan", scenario_files["plan"],
            "--backend", "analytic", "--init", str(tmp_path / "missing.pt"), "--out", str(tmp_path / "y.pt")]
    assert slung_main(argv) == 2
    assert "error:" in capsys.readouterr().err
