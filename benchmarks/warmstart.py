"""Learned warm starts versus IPOPT cold solves: the same run as

    slung evaluate warmstart --model warmstart-forest-3uav --suite forest-3uav --split test \
        --count 200 --json benchmarks/results/warmstart-forest-3uav.json --plots benchmarks/results

Prints the table (median, p90, max; success rate per method) and the bars, writes JSON and the
CDF plot. Any extra arguments are passed on (``--count 20``, ``--methods cold,learned-primal-dual``).

    .venv/bin/python benchmarks/warmstart.py [--count N] [...]
"""

from __future__ import annotations

import argparse
import sys

import harness

harness.single_threaded()


def main(argv: list[str]) -> int:
    from slung.learn.cli import add_learn_commands

    parser = argparse.ArgumentParser(prog="benchmarks/warmstart.py")
    add_learn_commands(parser.add_subparsers(dest="command"))
    defaults = ["evaluate", "warmstart", "--model", "warmstart-forest-3uav", "--suite", "forest-3uav",
                "--split", "test", "--count", "200",
                "--json", "benchmarks/results/warmstart-forest-3uav.json", "--plots", "benchmarks/results"]
    args = parser.parse_args(defaults + argv)
    return args.handler(args)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
