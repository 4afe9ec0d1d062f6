"""How well can any linear controller hold a two-UAV team's payload over the goal against the
disturbance preset's gusts? A bound from the swing mode across the UAVs' line, where the payload
is a pendulum held only by gravity.

The model (small angles, one axis: the horizontal normal to the line through the two UAVs):

    team    M  y_u'' = u + k (y_p - y_u) + F_u          M = sum of the UAV masses (kg)
    payload m  y_p'' =     k (y_u - y_p) + F_p          k = m g / h, h = the payload's drop (m)

with ``F_p`` and ``F_u`` the gusts (Ornstein-Uhlenbeck, ``wind_gust`` N per body, correlation
time ``wind_tau``), ``u`` the team's force across (N) and an integral of ``y_p``. Each design is
a discrete LQR at the control rate (weights on the payload error, its integral and the force),
flown either with every state and the gust known exactly (``full``: optimistic) or from the
preset's noisy positions and velocities through a Kalman filter (``measured``). Both ignore
the attitude loop's lag and the tilt bound, and treat the mode as linear: what they give is
more than a flown controller can get. A design counts only if its force stays within the
team's horizontal thrust bound (sum of ``thrust_xy_max_weight m_i g``) at its 99.9th
percentile and the UAVs' offset across from the payload within the one at which a cable's
azimuth ends the episode (``EnvConfig.swing_max_deg`` past its range) at its 99th. For each
scenario, at the nominal payload mass and at the preset's lightest (-20 %), the best design of
the sweep is reported: the payload's RMS error across, and the fraction of 1 s windows whose
mean error across is within the delivery tolerance (the delivery test's window; the error along
the line only adds to it).

    .venv/bin/python benchmarks/hold_bound.py --scenario paper-sim1 --suite forest-2uav --count 10 \\
        --json benchmarks/results/hold_bound-2uav.json

Plain numpy: the Riccati equations are solved by the structure-preserving doubling algorithm.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import harness

harness.single_threaded()

import numpy as np  # noqa: E402

CONTROL_DT = 0.02  # s: the envs' control period


@dataclass(frozen=True)
class SwingMode:
    """The across mode of a two-UAV team at hover (SI units)."""

    payload_mass: float  # kg
    team_mass: float  # kg
    drop: float  # m: payload below the UAVs' line
    gust: float  # N: standard deviation per body and axis
    gust_tau: float  # s
    noise_pos: float  # m
    noise_vel: float  # m/s
    force_max: float  # N: the team's horizontal thrust bound across
    offset_max: float  # m: the UAVs' offset across from the payload at which a cable's azimuth ends the episode
    g: float = 9.81


def dare(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, iterations: int = 60) -> np.ndarray:
    """Stabilising solution S of S = Q + A'SA - A'SB (R + B'SB)^-1 B'SA (doubling algorithm)."""
    ak, gk, hk = a.copy(), b @ np.linalg.solve(r, b.T), q.copy()
    eye = np.eye(len(a))
    for _ in range(iterations):
        w = np.linalg.inv(eye + gk @ hk)
        ak, gk, hk = ak @ w @ ak, gk + ak @ w @ gk @ ak.T, hk + ak.T @ hk @ w @ ak
        if np.abs(ak).max() < 1e-14:
            break
    return (hk + hk.T) / 2


def discretise(a: np.ndarray, b: np.ndarray, w: np.ndarray, dt: float) -> tuple[np.ndarray, ...]:
    """Zero-order-hold A, B and the process noise covariance of a continuous system (Van Loan)."""
    n, m = len(a), b.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a * dt, b * dt
    e = _expm(big)
    vl = np.block([[-a, w], [np.zeros((n, n)), a.T]]) * dt
    f = _expm(vl)
    wd = f[n:, n:].T @ f[:n, n:]
    return e[:n, :n], e[:n, n:], (wd + wd.T) / 2


def _expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (small, well-scaled a)."""
    s = max(0, int(np.ceil(np.log2(max(np.abs(a).sum(axis=1).max(), 1e-12)))) + 1)
    x = a / 2**s
    term, total = np.eye(len(a)), np.eye(len(a))
    for k in range(1, 20):
        term = term @ x / k
        total = total + term
    for _ in range(s):
        total = total @ total
    return total


def model(mode: SwingMode) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x = [y_u, v_u, y_p, v_p, F_p, F_u, integral of y_p]: A, B, continuous process noise W."""
    k, m, big_m = mode.payload_mass * mode.g / mode.drop, mode.payload_mass, mode.team_mass
    a = np.zeros((7, 7))
    a[0, 1] = a[2, 3] = a[6, 2] = 1.0
    a[1, 0], a[1, 2], a[1, 5] = -k / big_m, k / big_m, 1 / big_m
    a[3, 0], a[3, 2], a[3, 4] = k / m, -k / m, 1 / m
    a[4, 4] = a[5, 5] = -1 / mode.gust_tau
    b = np.zeros((7, 1))
    b[1, 0] = 1 / big_m
    w = np.zeros((7, 7))
    w[4, 4] = 2 * mode.gust**2 / mode.gust_tau
    w[5, 5] = 2 * 2 * mode.gust**2 / mode.gust_tau  # two UAVs' gusts, summed
    return a, b, w


def fly(mode: SwingMode, weights: tuple[float, float, float], measured: bool, seconds: float,
        tolerance: float, seed: int = 0) -> dict[str, float]:
    """One long closed-loop run of the LQR of ``weights`` (payload, integral, force): the
    payload's RMS error (m), the force's std and 99.9th percentile (N), and the fraction of 1 s
    windows with mean |error| <= ``tolerance``."""
    a, b, w = model(mode)
    ad, bd, wd = discretise(a, b, w, CONTROL_DT)
    q = np.zeros((7, 7))
    q[2, 2], q[6, 6] = weights[0], weights[1]
    q += 1e-9 * np.eye(7)
    r = np.array([[weights[2]]])
    s = dare(ad, bd, q, r)
    gain = np.linalg.solve(r + bd.T @ s @ bd, bd.T @ s @ ad)
    c = np.eye(7)[[0, 1, 2, 3, 6]]  # positions and velocities measured; the integral is the controller's own
    v = np.diag([mode.noise_pos**2 / 2, mode.noise_vel**2 / 2, mode.noise_pos**2, mode.noise_vel**2, 1e-12])
    p = dare(ad.T, c.T, wd + 1e-12 * np.eye(7), v)
    kalman = p @ c.T @ np.linalg.inv(c @ p @ c.T + v)
    rng = np.random.default_rng(seed)
    steps = int(seconds / CONTROL_DT)
    chol = np.linalg.cholesky(wd + 1e-15 * np.eye(7))
    noise_sd = np.sqrt(np.diag(v))
    x, xh = np.zeros(7), np.zeros(7)
    y_p, force, offset = np.empty(steps), np.empty(steps), np.empty(steps)
    for t in range(steps):
        if measured:
            xh = xh + kalman @ (c @ x + noise_sd * rng.standard_normal(5) - c @ xh)
            u = float(-(gain @ xh)[0])
        else:
            u = float(-(gain @ x)[0])
        x = ad @ x + bd[:, 0] * u + chol @ rng.standard_normal(7)
        xh = ad @ xh + bd[:, 0] * u
        y_p[t], force[t], offset[t] = x[2], u, x[0] - x[2]
    window = int(round(1.0 / CONTROL_DT))
    means = np.convolve(np.abs(y_p), np.ones(window) / window, "valid")
    return {"rms_m": float(np.sqrt(np.mean(y_p**2))), "force_std_n": float(force.std()),
            "force_p999_n": float(np.percentile(np.abs(force), 99.9)),
            "offset_p99_m": float(np.percentile(np.abs(offset), 99.0)), "delivered_fraction": float(np.mean(means <= tolerance))}


def best(mode: SwingMode, measured: bool, seconds: float, tolerance: float) -> dict[str, float]:
    """The design of the sweep with the largest delivered fraction (then the smallest RMS error)
    whose force stays within the thrust bound and whose UAVs stay within the swing limit's
    offset from the payload (at their 99.9th and 99th percentiles); a fraction of 0 where none
    of the sweep is admissible."""
    top: dict[str, float] = {"delivered_fraction": -1.0, "rms_m": math.inf}
    for qp in np.logspace(2, 7, 11):
        for qi in (0.0, qp / 10, qp):
            row = fly(mode, (float(qp), float(qi), 1.0), measured, seconds, tolerance)
            admissible = row["force_p999_n"] <= mode.force_max and row["offset_p99_m"] <= mode.offset_max
            better = (row["delivered_fraction"], -row["rms_m"]) > (top["delivered_fraction"], -top["rms_m"])
            if admissible and better:
                top = {**row, "q_payload": float(qp), "q_integral": float(qi)}
    if top["delivered_fraction"] < 0:
        return {"delivered_fraction": 0.0, "rms_m": math.nan, "force_std_n": math.nan, "admissible": False}
    return {**top, "admissible": True}


def swing_mode(scenario, config: dict[str, float], mass_factor: float = 1.0, swing_max_deg: float = 45.0) -> SwingMode:
    """The across mode of a two-UAV ``scenario`` at its goal, under the disturbance ``config``;
    a cable's azimuth ``swing_max_deg`` past its range ends an episode (``EnvConfig.swing_max_deg``)."""
    sy = scenario.system
    drop = float(np.mean(scenario.goal.uav_positions(sy)[:, 2]) - scenario.goal.payload[2])
    masses = np.asarray(sy.uav_mass, float)
    # the UAVs' offset across at which a cable's azimuth leaves its range by swing_max_deg
    horizontal = np.asarray(sy.cable_length, float) * np.cos(np.asarray(scenario.goal.beta, float))
    left = (math.radians(swing_max_deg) + np.asarray(scenario.alpha_range, float)
            - np.abs(np.asarray(scenario.goal.alpha, float) - np.asarray(scenario.start.alpha, float)))
    offset_max = float(np.min(horizontal * np.tan(np.clip(left, 0.0, math.radians(89.0)))))
    return SwingMode(payload_mass=float(sy.payload_mass) * mass_factor, team_mass=float(masses.sum()), drop=drop,
                     gust=config["wind_gust"], gust_tau=config.get("wind_tau", 1.0),
                     noise_pos=config["sensor_noise_pos"], noise_vel=config["sensor_noise_vel"],
                     force_max=float(scenario.limits.thrust_xy_max_weight * masses.sum() * sy.g),
                     offset_max=offset_max)


def main(argv: list[str] | None = None) -> int:
    from slung.envs import DISTURBANCES
    from slung.envs.task import DELIVERY_TOLERANCE

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", action="append", default=[], help="a two-UAV scenario (name or TOML)")
    parser.add_argument("--suite", help="a two-UAV suite")
    parser.add_argument("--split", default="test")
    parser.add_argument("--count", type=int, default=10)
    parser.add_argument("--seconds", type=float, default=600.0, help="simulated seconds per design")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)

    tasks = harness.tasks(args.scenario, [args.suite] if args.suite else [], args.split, args.count)
    config = {**DISTURBANCES, "wind_tau": 1.0}
    rows = []
    for name, scenario in tasks:
        if scenario.system.n != 2:
            raise SystemExit(f"{name}: {scenario.system.n} UAVs; the bound is for two-UAV teams")
        for factor in (1.0, 1.0 - config["payload_mass_error"]):
            mode = swing_mode(scenario, config, factor)
            row = {"task": name, "payload_mass": mode.payload_mass, "drop": mode.drop, "force_max": mode.force_max,
                   "offset_max": mode.offset_max}
            for info in ("full", "measured"):
                row[info] = best(mode, info == "measured", args.seconds, DELIVERY_TOLERANCE)
            rows.append(row)
            print(f"{name:24s} m={mode.payload_mass:.3f} kg drop={mode.drop:.2f} m offset<={mode.offset_max:.2f} m  "
                  + "  ".join(f"{k}: {row[k]['delivered_fraction'] * 100:5.1f} % (RMS {row[k]['rms_m'] * 100:.1f} cm,"
                              f" force sd {row[k]['force_std_n']:.1f} N)" for k in ("full", "measured")), flush=True)
    if args.json:
        harness.write_json(args.json, rows, benchmark="hold_bound", argv=sys.argv)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
