"""Stock SB3 PPO from scratch on slung/Track-v0 (or Reach-v0), the batched analytic env.

    PYTHONPATH=src python benchmarks/ppo_from_scratch.py --seeds 0 1 2 --steps 2000000 \\
        [--env slung/Track-v0] [--action force] [--n-envs 16] [--n-steps 128] \\
        [--out docs/ppo-from-scratch-track.json]

PPO with stable-baselines3's default hyper-parameters except ``n_envs`` / ``n_steps`` (the
rollout is n_envs x n_steps = 2048 steps, SB3's default size) and, where given, ``--lr`` and
``--log-std-init`` on
:func:`slung.envs.sb3.vec_env` (paper-sim2, the default reward). Every rollout logs the mean
return and success rate (``info["is_success"]``) of the episodes that ended in it; at the end
the policy flies ``--eval-episodes`` seeded episodes twice, with its mean action (``final``:
SB3's ``deterministic=True``) and sampled as in training (``final_stochastic``); ``--save DIR``
keeps each seed's model. Written as JSON and as a
figure (return and success vs steps, averaged over 20k-step windows, one line per seed) next
to it (``.png``); the JSON is a harness file (``results``: the runs; env, action, steps ... beside
them). ``--merge A.json B.json --out C.json`` joins runs made apart (one process per seed) into
one file and figure (older files, the runs at the top level, merge too).

``--multiagent``: multi-agent PPO from scratch on the PettingZoo env (``slung.envs.parallel_env``,
one agent per UAV) with parameter sharing through SuperSuit + SB3
(:func:`slung.envs.sb3.multiagent_vec_env`: one vector slot per agent, one policy for all);
``--n-steps`` is then per slot (a rollout is n_envs x n x n_steps agent steps), ``--steps``
counts agent steps, and the final evaluation flies the deterministic shared policy per agent
in the PettingZoo env:

    PYTHONPATH=src python benchmarks/ppo_from_scratch.py --multiagent --seeds 0 1 2 --steps 3000000 \
        --n-envs 8 --n-steps 128 --out docs/ppo-from-scratch-ma-track.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import harness

harness.single_threaded()

import numpy as np  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

from slung.envs.sb3 import vec_env  # noqa: E402

#: the harness's own keys of a result file (the rest is the run's header: env, action, steps, ...)
HARNESS_KEYS = ("benchmark", "command", "results", "machine")


class Curve(BaseCallback):
    """Per rollout: steps so far, mean return and success rate of the episodes ended in it."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[dict] = []
        self._returns: list[float] = []
        self._success: list[bool] = []

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"]):
            if done:
                self._returns.append(info["episode"]["r"])
                self._success.append(bool(info.get("is_success", False)))
        return True

    def _on_rollout_end(self) -> None:
        if self._returns:
            self.rows.append({"steps": int(self.num_timesteps), "return": float(np.mean(self._returns)),
                              "success": float(np.mean(self._success)), "episodes": len(self._returns)})
        self._returns, self._success = [], []


def train(env_id: str, action: str, seed: int, steps: int, n_envs: int, n_steps: int, eval_episodes: int,
          multiagent: bool = False, save: Path | None = None, ppo: dict | None = None) -> dict:
    if multiagent:
        from slung.envs.sb3 import multiagent_vec_env

        venv = multiagent_vec_env(n_envs=n_envs, seed=seed, scenario="paper-sim2", action=action, task=task_of(env_id))
    else:
        venv = vec_env(env_id, n_envs=n_envs, seed=seed, scenario="paper-sim2", action=action)
    ppo = dict(ppo or {})
    policy_kwargs = {"log_std_init": ppo.pop("log_std_init")} if "log_std_init" in ppo else None
    if ppo.pop("lr_schedule", "constant") == "linear":  # SB3 calls it with the progress left, 1 -> 0
        start = ppo.get("learning_rate", 3e-4)
        ppo["learning_rate"] = lambda progress_left: start * progress_left
    model = PPO("MlpPolicy", venv, n_steps=n_steps, seed=seed, verbose=0, device="cpu", policy_kwargs=policy_kwargs,
                **ppo)
    curve = Curve()
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, callback=curve)
    wall = round(time.perf_counter() - t0, 1)
    if save is not None:
        save.mkdir(parents=True, exist_ok=True)
        model.save(save / f"seed-{seed}.zip")
    run = {"seed": seed, "wall_s": wall, "curve": curve.rows}
    for key, deterministic in (("final", True), ("final_stochastic", False)):
        run[key] = (evaluate_multiagent(model, env_id, action, seed, eval_episodes, deterministic) if multiagent
                    else evaluate(model, env_id, action, seed, eval_episodes, deterministic))
    return run


def task_of(env_id: str) -> str:
    return "reach" if "Reach" in env_id else "track"


def evaluate_multiagent(model, env_id: str, action: str, seed: int, episodes: int, deterministic: bool = True) -> dict:
    """The shared policy (its mean action, or sampled), one action per agent, in the PettingZoo env."""
    from slung.envs import parallel_env

    env = parallel_env(scenario="paper-sim2", action=action, task=task_of(env_id))
    returns, success = [], []
    for k in range(episodes):
        observations, _ = env.reset(seed=10_000 + seed + k)
        total, info = 0.0, {}
        while env.agents:
            observations, rewards, _, _, infos = env.step(
                {a: model.predict(o, deterministic=deterministic)[0] for a, o in observations.items()})
            total += float(np.mean(list(rewards.values())))
            info = next(iter(infos.values()))
        returns.append(total)
        success.append(bool(info["is_success"]))
    return {"episodes": episodes, "return": float(np.mean(returns)), "success": float(np.mean(success))}


def evaluate(model, env_id: str, action: str, seed: int, episodes: int, deterministic: bool = True) -> dict:
    """Mean return and success rate of the policy (its mean action, or sampled) over ``episodes`` episodes."""
    test = vec_env(env_id, n_envs=episodes, seed=10_000 + seed, scenario="paper-sim2", action=action)
    obs, returns, success = test.reset(), np.full(episodes, np.nan), np.zeros(episodes, bool)
    while np.isnan(returns).any():
        obs, _, dones, infos = test.step(model.predict(obs, deterministic=deterministic)[0])
        for i in np.flatnonzero(dones & np.isnan(returns)):
            returns[i], success[i] = infos[i]["episode"]["r"], infos[i]["is_success"]
    return {"episodes": episodes, "return": float(returns.mean()), "success": float(success.mean())}


def windows(curve: list[dict], width: int = 20_000) -> tuple[list[float], list[float], list[float]]:
    """(steps, return, success) averaged over windows of ``width`` steps, episode-weighted."""
    out: dict[int, list] = {}
    for row in curve:
        out.setdefault(row["steps"] // width, []).append(row)
    steps, ret, succ = [], [], []
    for k in sorted(out):
        rows, n = out[k], sum(r["episodes"] for r in out[k])
        steps.append((k + 0.5) * width)
        ret.append(sum(r["return"] * r["episodes"] for r in rows) / n)
        succ.append(100 * sum(r["success"] * r["episodes"] for r in rows) / n)
    return steps, ret, succ


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_r, ax_s) = plt.subplots(1, 2, figsize=(10, 3.6))
    for run in result["runs"]:
        steps, ret, succ = windows(run["curve"])
        line, = ax_r.plot(steps, ret, label=f"seed {run['seed']}")
        ax_s.plot(steps, succ, label=f"seed {run['seed']}", color=line.get_color())
        if run.get("final") or run.get("final_stochastic"):
            end = run["curve"][-1]["steps"]
        if run.get("final"):  # the deterministic policy at the end: a star
            ax_r.plot(end, run["final"]["return"], "*", ms=11, color=line.get_color())
            ax_s.plot(end, 100 * run["final"]["success"], "*", ms=11, color=line.get_color())
        if run.get("final_stochastic"):  # the sampled policy at the end: a ring
            ax_s.plot(end, 100 * run["final_stochastic"]["success"], "o", ms=9, mfc="none", color=line.get_color())
    steps = "agent steps (one per UAV per env step)" if result.get("multiagent") else "environment steps"
    ax_r.set(xlabel=steps, ylabel="mean episode return", title=f"{result['env']} ({result['action']})")
    ax_s.set(xlabel=steps, ylabel="is_success (%)", ylim=(-2, 102),
              title="is_success, 20k-step windows\n(final: star mean action, ring sampled)")
    ax_r.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def save(result: dict, path: Path) -> None:
    """A harness JSON (``results``: the runs; the header beside them) and its figure (``.png``)."""
    harness.write_json(path, result["runs"], benchmark="ppo_from_scratch", argv=sys.argv,
                       **{k: v for k, v in result.items() if k != "runs"})
    plot(result, path.with_suffix(".png"))


def load(path: Path) -> dict:
    """``{header..., "runs"}`` of a result file: a harness JSON, or an older one (the runs at the top)."""
    doc = harness.read_json(path)
    if harness.results_of(doc) is doc:
        return doc
    return {**{k: v for k, v in doc.items() if k not in HARNESS_KEYS}, "runs": harness.results_of(doc)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="slung/Track-v0")
    parser.add_argument("--action", default="force")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=2_000_000)
    parser.add_argument("--n-envs", type=int, default=16)
    parser.add_argument("--n-steps", type=int, default=128)
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--out", type=Path, default=Path("docs/ppo-from-scratch-track.json"))
    parser.add_argument("--merge", type=Path, nargs="+", default=None, help="join these result files into --out")
    parser.add_argument("--save", type=Path, default=None, help="folder for each seed's model (seed-K.zip)")
    parser.add_argument("--lr", type=float, default=None, help="PPO learning rate (default SB3's, 3e-4)")
    parser.add_argument("--log-std-init", type=float, default=None,
                        help="initial log std of the Gaussian policy (default SB3's, 0)")
    parser.add_argument("--lr-schedule", choices=["constant", "linear"], default="constant",
                        help="linear: the learning rate falls to 0 over the budget")
    parser.add_argument("--batch-size", type=int, default=None, help="PPO minibatch size (default SB3's, 64)")
    parser.add_argument("--n-epochs", type=int, default=None, help="PPO epochs per rollout (default SB3's, 10)")
    parser.add_argument("--multiagent", action="store_true",
                        help="the PettingZoo env, one PPO policy shared by the agents (SuperSuit + SB3)")
    args = parser.parse_args()
    if args.merge:
        parts = [load(p) for p in args.merge]
        save({**parts[0], "runs": [run for part in parts for run in part["runs"]]}, args.out)
        return
    ppo = {k: v for k, v in (("learning_rate", args.lr), ("log_std_init", args.log_std_init),
                             ("batch_size", args.batch_size), ("n_epochs", args.n_epochs),
                             ("lr_schedule", None if args.lr_schedule == "constant" else args.lr_schedule))
           if v is not None}
    result = {"env": args.env + (" (PettingZoo, shared policy)" if args.multiagent else ""), "action": args.action,
              "ppo": ppo,
              "scenario": "paper-sim2", "steps": args.steps, "n_envs": args.n_envs, "n_steps": args.n_steps,
              "multiagent": args.multiagent, "runs": []}
    for seed in args.seeds:
        run = train(args.env, args.action, seed, args.steps, args.n_envs, args.n_steps, args.eval_episodes,
                    args.multiagent, args.save, ppo)
        result["runs"].append(run)
        print(json.dumps({"seed": seed, "wall_s": run["wall_s"], "final": run["final"],
                          "final_stochastic": run["final_stochastic"]}), flush=True)
        save(result, args.out)


if __name__ == "__main__":
    main()
