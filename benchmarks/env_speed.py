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
batch). Targets: MuJoCo single env >= 20x real time; analytic batched >= 1e6 UAV-steps/s.

Single-env speed against the physics, printed at the end of the same run: the **physics
ceiling** of the MuJoCo env is the raw ``mj_step`` rate of its own model divided by the physics
steps per control step (10 at 2 ms); targets: the MuJoCo Track-v0 env >= 0.5x that ceiling, the
analytic single env >= 3x the MuJoCo env. ``--single-only`` times just the rows these need.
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
    return {"physics steps/s": steps / wall, "rt": steps * model.opt.timestep / wall, "substeps": sim.substeps}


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


def single_env_rounds(scenario, plan, steps: int, rounds: int, no_end: dict) -> dict:
    """The ceiling and both single envs timed in alternation, ``rounds`` times (one round: the
    raw ``mj_step`` of the env's own model for ``10 steps`` physics steps, then ``steps`` steps of
    the MuJoCo env and of the analytic env): each round's ratios come from runs seconds apart,
    so a machine whose load drifts (a shared one) moves both sides of a ratio alike. Medians."""
    import mujoco

    from slung.envs import TrackEnv

    envs = {"mujoco": TrackEnv(plan=plan, backend="mujoco", **no_end), "analytic": TrackEnv(plan=plan, **no_end)}
    sim = envs["mujoco"].episodes.core.sims[0]
    model, data, substeps = sim.model, sim.data, sim.substeps
    for env in envs.values():  # warm-up (first calls, caches)
        bench_env(env, max(1, steps // 10), 1)
    ceiling, mj_over, an_over, rates = [], [], [], {"mujoco": [], "analytic": []}
    for _ in range(rounds):
        envs["mujoco"].reset(seed=0)
        physics = substeps * steps
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, physics)
        c = physics / (time.perf_counter() - t0) / substeps  # env steps/s the physics alone allows
        r = {name: 1.0 / bench_env(env, steps, 1)["wall_per_step"] for name, env in envs.items()}
        ceiling.append(c)
        mj_over.append(r["mujoco"] / c)
        an_over.append(r["analytic"] / r["mujoco"])
        for name in r:
            rates[name].append(r[name])
    med = harness.median
    return {"physics_ceiling_env_steps_per_s": med(ceiling), "physics_steps_per_control_step": substeps,
            "mujoco_env_steps_per_s": med(rates["mujoco"]), "analytic_env_steps_per_s": med(rates["analytic"]),
            "mujoco_env_over_ceiling": med(mj_over), "analytic_env_over_mujoco_env": med(an_over),
            "rounds": rounds, "mujoco_env_over_ceiling_range": [min(mj_over), max(mj_over)],
            "analytic_env_over_mujoco_env_range": [min(an_over), max(an_over)]}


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
    parser.add_argument("--rounds", type=int, default=7, help="alternating rounds of the single-env ratios")
    parser.add_argument("--single-only", action="store_true",
                        help="only the single-env rows and the ceiling (no vector envs, no batches)")
    args = parser.parse_args(argv)

    import slung
    from slung.envs import TrackEnv, TransportVectorEnv
    from slung.envs.scenarios import plan_for

    scenario = slung.Scenario.load(args.scenario)
    n = scenario.system.n
    print(f"planning {scenario.name} for the track task ...", file=sys.stderr)
    plan = plan_for(scenario, args.plan)
    no_end = {"tension_lost_time": 1e6}  # keep episodes running through the timed steps
    raw = bench_raw_mujoco(scenario, 10 * args.steps, args.repeats)
    rows = [row("mj_step raw", raw, n),
            row("MujocoSim.step (attitude law)", bench_mujoco_sim(scenario, args.steps, args.repeats), n),
            row("env mujoco (Track-v0)", bench_env(TrackEnv(plan=plan, backend="mujoco", **no_end), args.steps,
                                                   args.repeats), n),
            row("env analytic (Track-v0)", bench_env(TrackEnv(plan=plan, **no_end), args.steps, args.repeats), n)]
    if not args.single_only:
        rows.insert(3, row(f"vector mujoco B={args.mujoco_batch}",
                           bench_env(TransportVectorEnv(args.mujoco_batch, task="track", plan=plan, backend="mujoco",
                                                        **no_end),
                                     max(10, args.steps // args.mujoco_batch), args.repeats), n))
    for batch in () if args.single_only else (int(b) for b in args.batches.split(",")):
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
    single = single_env_rounds(scenario, plan, args.steps, args.rounds, no_end)
    ceiling = single["physics_ceiling_env_steps_per_s"]
    print(f"\nsingle env, {args.rounds} alternating rounds (medians): physics ceiling {ceiling:.4g} env steps/s "
          f"(raw mj_step rate / {single['physics_steps_per_control_step']} physics steps per control step); "
          f"MuJoCo env {single['mujoco_env_steps_per_s']:.4g}/s = {single['mujoco_env_over_ceiling']:.2f}x the "
          f"ceiling (>= 0.5x: {'met' if single['mujoco_env_over_ceiling'] >= 0.5 else 'NOT met'}); analytic env "
          f"{single['analytic_env_steps_per_s']:.4g}/s = {single['analytic_env_over_mujoco_env']:.2f}x the MuJoCo env "
          f"(>= 3x: {'met' if single['analytic_env_over_mujoco_env'] >= 3 else 'NOT met'})")
    if not args.single_only:
        best = max(r["uav_steps_per_s"] for r in rows if r["case"].startswith("vector analytic"))
        print(f"targets: MuJoCo single env {mj['real_time_factor']:.1f}x real time (>= 20x: "
              f"{'met' if mj['real_time_factor'] >= 20 else 'NOT met'}); analytic batched {best:.3g} UAV-steps/s "
              f"(>= 1e6: {'met' if best >= 1e6 else 'NOT met'})")
    if args.json:
        from slung.model.compiled import wanted

        harness.write_json(args.json, {"scenario": scenario.name, "compiled": wanted(), "single_env": single,
                                       "rows": rows}, benchmark="env_speed", argv=sys.argv, repeats=args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
