"""Throughput of the simulators and environments at the default control rate (50 Hz).

    .venv/bin/python benchmarks/env_speed.py [--scenario paper-sim2] [--repeats 5] [--json out.json]

Rows (median of ``--repeats`` timed runs, each after a warm-up):

* ``mj_step raw``: ``mujoco.mj_step`` on the generated model, nothing else (the ceiling);
* ``MujocoSim.step``: one control period = 10 physics steps + the attitude law at 250 Hz;
* ``env mujoco``: ``TrackEnv.step`` (MuJoCo backend) under the expert's actions (the expert's
  own time is not counted); ``vector mujoco B``: the native vector env with B MuJoCo copies;
* ``AnalyticSim.step B``: the batched RK4 model alone; ``vector analytic B``: the native
  vector env (actions, model, observations, rewards, costs, terminations) with B copies.

Columns: env steps/s (control periods of one copy per second, summed over the batch),
UAV-steps/s (times n), real-time factor (simulated seconds per wall second, summed over the
batch). Targets: MuJoCo single env >= 20x real time; analytic batched >= 1e6
UAV-steps/s.
"""

from __future__ import annotations

import argparse
import sys
import time

import harness

harness.single_threaded()

import numpy as np  # noqa: E402


def timed(run, steps: int, repeats: int) -> float:
    """Median wall seconds per call of ``run(steps)`` over ``repeats`` runs (after a warm-up)."""
    run(max(1, steps // 10))
    return harness.median(harness.timed(lambda: run(steps), repeats, warmup=0))


def bench_raw_mujoco(scenario, steps: int, repeats: int) -> dict:
    import mujoco

    from slung.sim.mujoco_backend import MujocoSim

    sim = MujocoSim(scenario)
    hover = sim.system.hover_control(np.array(scenario.start.alpha), np.array(scenario.start.beta)).reshape(-1, 3)
    sim.step(hover)  # a realistic state with taut cables and thrust on
    model, data = sim.model, sim.data
    start = (data.qpos.copy(), data.qvel.copy(), data.ctrl.copy())

    def run(k):
        data.qpos[:], data.qvel[:], data.ctrl[:] = start
        for _ in range(k):
            mujoco.mj_step(model, data)

    wall = timed(run, steps, repeats)
    return {"physics steps/s": steps / wall, "rt": steps * model.opt.timestep / wall}


def bench_mujoco_sim(scenario, steps: int, repeats: int) -> dict:
    from slung.sim.mujoco_backend import MujocoSim

    sim = MujocoSim(scenario)
    x0 = np.concatenate([scenario.start.q(), np.zeros(scenario.system.nq)])[None]
    hover = sim.system.hover_control(np.array(scenario.start.alpha), np.array(scenario.start.beta)).reshape(-1, 3)

    def run(k):
        sim.set_state(x0)
        for _ in range(k):
            sim.step(hover)

    return {"wall_per_step": timed(run, steps, repeats) / steps, "dt": sim.control_dt, "batch": 1}


def bench_env(env, steps: int, repeats: int) -> dict:
    """Time ``env.step`` under expert actions; the expert's computation is not counted."""
    def run(k):
        env.reset(seed=0)
        spent = 0.0
        for _ in range(k):
            action = env.expert_action()
            t0 = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            spent += time.perf_counter() - t0
            if np.any(terminated) or np.any(truncated):
                env.reset()
        run.spent = spent

    per = []
    run(max(1, steps // 10))
    for _ in range(repeats):
        run(steps)
        per.append(run.spent / steps)
    batch = getattr(env, "num_envs", 1)
    return {"wall_per_step": harness.median(per), "dt": env.episodes.config.control_dt, "batch": batch}


def bench_analytic_sim(scenario, batch: int, steps: int, repeats: int) -> dict:
    from slung.sim import AnalyticSim
    from slung.sim.flight import ANALYTIC_STEP

    sim = AnalyticSim(scenario.system, batch, dt=ANALYTIC_STEP, substeps=1)  # as the envs integrate
    x0 = np.concatenate([scenario.start.q(), np.zeros(scenario.system.nq)])
    u = np.tile(scenario.system.hover_control(np.array(scenario.start.alpha), np.array(scenario.start.beta)), (batch, 1))

    def run(k):
        sim.set_state(np.tile(x0, (batch, 1)))
        for _ in range(k):
            sim.step(u)

    return {"wall_per_step": timed(run, steps, repeats) / steps, "dt": sim.control_dt, "batch": batch}


def row(name: str, result: dict, n: int) -> dict:
    if "wall_per_step" in result:
        env_steps = result["batch"] / result["wall_per_step"]
        return {"case": name, "env_steps_per_s": env_steps, "uav_steps_per_s": env_steps * n,
                "real_time_factor": env_steps * result["dt"]}
    return {"case": name, "env_steps_per_s": result["physics steps/s"], "uav_steps_per_s": None,
            "real_time_factor": result["rt"], "note": "physics steps (2 ms)"}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper-sim2")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=500, help="env steps per timed run (single env)")
    parser.add_argument("--batches", default="1,1024,4096,16384", help="analytic batch sizes")
    parser.add_argument("--mujoco-batch", type=int, default=8)
    parser.add_argument("--plan", default=None, help="a saved plan (.npz) to skip planning")
    parser.add_argument("--json", default=None, help="also write the rows here")
    args = parser.parse_args(argv)

    import slung
    from slung.envs import TrackEnv, TransportVectorEnv
    from slung.envs.scenarios import plan_for

    scenario = slung.Scenario.load(args.scenario)
    n = scenario.system.n
    print(f"planning {scenario.name} for the track task ...", file=sys.stderr)
    plan = plan_for(scenario, args.plan)
    no_end = {"tension_lost_time": 1e6}  # keep episodes running through the timed steps
    rows = [row("mj_step raw", bench_raw_mujoco(scenario, 10 * args.steps, args.repeats), n),
            row("MujocoSim.step (attitude law)", bench_mujoco_sim(scenario, args.steps, args.repeats), n),
            row("env mujoco (Track-v0)", bench_env(TrackEnv(plan=plan, backend="mujoco", **no_end), args.steps,
                                                   args.repeats), n),
            row(f"vector mujoco B={args.mujoco_batch}",
                bench_env(TransportVectorEnv(args.mujoco_batch, task="track", plan=plan, backend="mujoco", **no_end),
                          max(10, args.steps // args.mujoco_batch), args.repeats), n),
            row("env analytic (Track-v0)", bench_env(TrackEnv(plan=plan, **no_end), args.steps, args.repeats), n)]
    for batch in (int(b) for b in args.batches.split(",")):
        steps = max(20, min(args.steps, 200_000 // batch))
        rows.append(row(f"AnalyticSim.step B={batch}", bench_analytic_sim(scenario, batch, steps, args.repeats), n))
        env = TransportVectorEnv(batch, task="track", plan=plan, **no_end)
        rows.append(row(f"vector analytic B={batch}", bench_env(env, steps, args.repeats), n))
    print(f"\nenv_speed: {scenario.name}, n = {n} UAVs, control period 20 ms, medians of {args.repeats} runs")
    head = f"{'case':<34}{'env steps/s':>14}{'UAV-steps/s':>14}{'x real time':>13}"
    print(head)
    print("-" * len(head))
    for r in rows:
        uav = "" if r["uav_steps_per_s"] is None else f"{r['uav_steps_per_s']:.3g}"
        note = f"  ({r['note']})" if "note" in r else ""
        print(f"{r['case']:<34}{r['env_steps_per_s']:>14.4g}{uav:>14}{r['real_time_factor']:>13.1f}{note}")
    mj = next(r for r in rows if r["case"].startswith("env mujoco"))
    best = max(r["uav_steps_per_s"] for r in rows if r["case"].startswith("vector analytic"))
    print(f"\ntargets: MuJoCo single env {mj['real_time_factor']:.1f}x real time (>= 20x: "
          f"{'met' if mj['real_time_factor'] >= 20 else 'NOT met'}); analytic batched {best:.3g} UAV-steps/s "
          f"(>= 1e6: {'met' if best >= 1e6 else 'NOT met'})")
    if args.json:
        harness.write_json(args.json, {"scenario": scenario.name, "rows": rows}, benchmark="env_speed",
                           argv=sys.argv, repeats=args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
