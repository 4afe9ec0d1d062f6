"""Would a structure-exploiting solver (fatrop, in CasADi's wheel) beat IPOPT + MUMPS here?

    .venv/bin/python benchmarks/fatrop_stage_shape.py [--fatrop-iterations 30]

Fatrop factorises each stage's block densely (a Riccati recursion), which pays off for the
small stages of most optimal control problems. A stage of the planner's NLP is large and
sparse: paper-sim2's interval has 19 states (x and t_N, which fatrop needs carried along as a
state), 198 controls (9 thrusts, 45 accelerations, 144 OBCA multipliers) and 172 path rows (72
equalities: equations of motion and OBCA equalities; 100 inequalities). Rewriting the planner
in fatrop's stage layout is a large change, so this measures first, on a synthetic NLP of that
stage shape (N = 25, random sparse couplings, a nonlinear dynamics and path rows): the time per
iteration of fatrop (manual structure) against IPOPT + MUMPS with the planner's settings. The
synthetic NLP is denser than the planner's, so only the ratio means anything.
"""

from __future__ import annotations

import argparse
import time

import harness

harness.single_threaded()

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402

N, NX, NU, N_EQ, N_IN = 25, 19, 198, 72, 100


def synthetic_ocp(seed: int = 0) -> tuple[dict, dict[str, np.ndarray], list[bool]]:
    """(nlp, bounds, equality flags) with variables [x0 u0 x1 u1 ... xN uN] and rows, per
    stage, [dynamics (NX), equalities (N_EQ), inequalities (N_IN)], the layout fatrop reads."""
    rng = np.random.default_rng(seed)

    def sparse(rows: int, cols: int, density: float) -> ca.DM:
        return ca.DM(rng.normal(size=(rows, cols)) * (rng.random((rows, cols)) < density))

    A, B = ca.DM.eye(NX) + 0.1 * sparse(NX, NX, 0.2), 0.1 * sparse(NX, NU, 0.05)
    E, F = sparse(N_EQ, NX + NU, 0.04), sparse(N_IN, NX + NU, 0.04)
    xs = [ca.SX.sym(f"x{k}", NX) for k in range(N + 1)]
    us = [ca.SX.sym(f"u{k}", NU) for k in range(N + 1)]
    rows, lbg, ubg, equality, cost = [], [], [], [], 0
    for k in range(N + 1):
        z = ca.vertcat(xs[k], us[k])
        if k < N:
            rows.append(xs[k + 1] - (A @ xs[k] + B @ us[k] + 0.01 * ca.sin(xs[k])))
            lbg, ubg, equality = lbg + [0.0] * NX, ubg + [0.0] * NX, equality + [True] * NX
        rows += [E @ z + 0.05 * ca.sin(E @ z) - 0.1, F @ z + 0.05 * (F @ z) ** 2]
        lbg += [0.0] * N_EQ + [-1.0] * N_IN
        ubg += [0.0] * N_EQ + [1.0] * N_IN
        equality += [True] * N_EQ + [False] * N_IN
        cost += 0.01 * ca.sumsqr(z) + 0.1 * ca.sum1(xs[k])
    w = ca.vertcat(*[ca.vertcat(x, u) for x, u in zip(xs, us)])
    nw = w.shape[0]
    bounds = {"lbg": np.array(lbg), "ubg": np.array(ubg), "lbx": np.full(nw, -10.0), "ubx": np.full(nw, 10.0)}
    return {"x": w, "f": cost, "g": ca.vertcat(*rows)}, bounds, equality


def per_iteration(solver: ca.Function, bounds: dict[str, np.ndarray]) -> tuple[float, int, str]:
    """(ms per iteration, iterations, return status) of one solve from x0 = 0.1."""
    t0 = time.perf_counter()
    solver(x0=0.1, **bounds)
    wall = time.perf_counter() - t0
    stats = solver.stats()
    iterations = int(stats["iter_count"])
    return 1e3 * wall / max(iterations, 1), iterations, str(stats["return_status"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fatrop-iterations", type=int, default=30, help="fatrop's max_iter (its time per "
                        "iteration is what is measured; it does not converge on this NLP within 1000)")
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args(argv)
    nlp, bounds, equality = synthetic_ocp()
    solvers = {
        "ipopt+mumps": ca.nlpsol("ipopt", "ipopt", nlp, {"print_time": False, "ipopt": {
            "print_level": 0, "sb": "yes", "linear_solver": "mumps", "mumps_pivot_order": 6,
            "mu_strategy": "adaptive"}}),
        "fatrop": ca.nlpsol("fatrop", "fatrop", nlp, {
            "print_time": False, "structure_detection": "manual", "N": N, "nx": [NX] * (N + 1),
            "nu": [NU] * (N + 1), "ng": [N_EQ + N_IN] * (N + 1), "equality": equality,
            "fatrop": {"print_level": 0, "max_iter": args.fatrop_iterations}}),
    }
    for name, solver in solvers.items():
        runs = [per_iteration(solver, bounds) for _ in range(args.runs)]
        ms = sorted(r[0] for r in runs)[len(runs) // 2]
        print(f"{name:<12} {ms:7.1f} ms per iteration (median of {args.runs}), {runs[0][1]} iterations, "
              f"status {runs[0][2]}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
