"""Cold start of ``slung/Track-v0``: a fresh process plans; the next fresh process loads the plan.

    PYTHONPATH=src python benchmarks/env_cold_start.py [--scenario paper-sim2] [--runs 2]

Runs ``gymnasium.make("slung/Track-v0", scenario=...)`` and ``reset()`` in new Python
processes sharing one empty plan cache (a temporary ``SLUNG_CACHE_DIR``): the first plans
(and writes the cache), each later one finds the plan on disk. Prints per process the seconds
of make + reset (after the imports), of the imports, and of the whole process.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import harness

harness.single_threaded()  # the children inherit it

CHILD = """
import time, json
t0 = time.perf_counter()
import gymnasium, slung.envs
t1 = time.perf_counter()
env = gymnasium.make("slung/Track-v0", scenario={scenario!r})
env.reset(seed=0)
t2 = time.perf_counter()
print(json.dumps({{"imports_s": t1 - t0, "make_reset_s": t2 - t1}}))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper-sim2")
    parser.add_argument("--runs", type=int, default=2, help="fresh processes (the first plans)")
    args = parser.parse_args()
    src = str(Path(__file__).resolve().parents[1] / "src")
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "SLUNG_CACHE_DIR": cache, "PYTHONPATH": src}
        for run in range(args.runs):
            t0 = time.perf_counter()
            out = subprocess.run([sys.executable, "-c", CHILD.format(scenario=args.scenario)], env=env,
                                 capture_output=True, text=True, check=True)
            row = json.loads(out.stdout.strip().splitlines()[-1])
            row.update(process=run + 1, cache="cold" if run == 0 else "warm", process_s=time.perf_counter() - t0,
                       said=out.stderr.strip().splitlines()[-1] if out.stderr.strip() else "")
            print(json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in row.items()}), flush=True)


if __name__ == "__main__":
    main()
