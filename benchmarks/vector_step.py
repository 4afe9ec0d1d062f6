"""UAV-steps/s of the native analytic vector env under the expert (its step only), one figure.

Small enough to run alternately on two trees for a side-by-side ratio, e.g. against an older
commit checked out with ``git worktree add /tmp/old REV``:

    .venv/bin/python benchmarks/vector_step.py
    PYTHONPATH=/tmp/old/src .venv/bin/python benchmarks/vector_step.py
"""

from __future__ import annotations

import argparse
import time

import harness

harness.single_threaded()

import slung  # noqa: E402
from slung.envs import TransportVectorEnv  # noqa: E402
from slung.envs.scenarios import plan_for  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper-sim2")
    parser.add_argument("--plan", default="out/demo/plan.npz", help="a saved plan (planned if missing)")
    parser.add_argument("--batch", type=int, default=4096)
    parser.add_argument("--steps", type=int, default=60)
    args = parser.parse_args(argv)
    scenario = slung.Scenario.load(args.scenario)
    from pathlib import Path

    plan = plan_for(scenario, args.plan if Path(args.plan).exists() else None)
    env = TransportVectorEnv(args.batch, task="track", plan=plan, tension_lost_time=1e6)
    env.reset(seed=0)
    spent = 0.0
    for _ in range(args.steps):
        action = env.expert_action()
        t0 = time.perf_counter()
        env.step(action)
        spent += time.perf_counter() - t0
    print(f"{args.steps * args.batch * scenario.system.n / spent:.3g} UAV-steps/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
