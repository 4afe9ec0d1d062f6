"""``slung demo``: plan a scenario, fly the plan in MuJoCo with the expert, report and draw it.

    slung demo paper-sim2 --out out/demo        (what ``make demo`` runs)

Steps: plan (``slung.plan``), check the plan (``slung.verify``, its table printed), fly it in
MuJoCo with the expert controller (cascade PID + swing damper, :mod:`slung.control.expert`) and,
for comparison, in the analytic backend; print the flight metrics (payload error at the end,
min clearance, min UAV distance, max swing, time with a slack cable) and the analytic-MuJoCo
drift; write the figures (planned vs flown, like the paper's Fig. 6-8 / 11-13), a GIF and
``metrics.json`` into the output folder, whose path is printed at the end. Beside the expert it
flies the best controller, the re-planner (:class:`slung.Replanner`), in the same MuJoCo world,
and says which delivered. Exit status 0 when one of them delivers the payload within 5 cm of
the goal with no contact, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

DELIVERY_TOLERANCE = 0.05  # m: the expert flight is delivered within 5 cm of the goal


def add_demo_commands(subparsers: argparse._SubParsersAction) -> None:
    """Register ``slung demo``."""
    p = subparsers.add_parser("demo", help="plan, fly the plan in MuJoCo with the expert, print and draw it",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario", nargs="?", default="paper-sim2", metavar="PATH_OR_NAME",
                   help="a shipped scenario name or a TOML file (default paper-sim2)")
    p.add_argument("--out", type=Path, default=Path("out/demo"), metavar="DIR", help="output folder (default out/demo)")
    p.add_argument("--plan", type=Path, default=None, metavar="PLAN.npz", help="fly this saved plan instead of planning")
    p.add_argument("--hold", type=float, default=5.0, metavar="S", help="hover over the goal after t_N (default 5 s)")
    p.add_argument("--no-gif", action="store_true", help="skip the GIF (it needs OpenGL)")
    p.set_defaults(handler=run_demo_command)


def run_demo_command(args: argparse.Namespace) -> int:
    """Handler of ``slung demo``."""
    result = run_demo(args.scenario, args.out, plan_path=args.plan, hold=args.hold, gif=not args.no_gif)
    return 0 if result["delivered"] else 1


def run_demo(scenario, out: Path, *, plan=None, plan_path: Path | None = None, hold: float = 5.0,
             gif: bool = True, echo=print) -> dict:
    """The demo (see the module docstring); returns the metrics written to ``metrics.json``.
    ``plan`` (a Plan) or ``plan_path`` skip the planning step."""
    from slung.errors import ValidationError
    from slung.infra.gl_backend import choose_gl_backend

    if not hold >= 0:
        raise ValidationError("hold", f"must be >= 0 s, got {hold!r}")
    out = Path(out)
    gl = choose_gl_backend() if gif else None  # before MuJoCo is imported: it fixes its GL back-end then
    import slung
    from slung.sim.flight import fly_plan

    sc = scenario if isinstance(scenario, slung.Scenario) else slung.Scenario.load(scenario)
    echo(f"slung demo: {sc.name} — {sc.system.n} UAVs, payload {sc.system.payload_mass} kg, "
         f"{len(sc.obstacles)} obstacles")
    plan = _get_plan(sc, plan, plan_path, echo)
    out.mkdir(parents=True, exist_ok=True)
    plan.save(out / "plan.npz")
    report = _verify(plan, echo)
    echo("\n== expert flight (MuJoCo: rigid quadrotors, tendon cables, contacts; cascade PID + swing damper)")
    t0 = time.perf_counter()
    flown = fly_plan(plan, "mujoco", hold=hold)
    wall = time.perf_counter() - t0
    analytic = fly_plan(plan, "analytic", hold=hold)
    from slung.plot.flight import backend_drift

    drift = backend_drift(flown, analytic)
    m = flown.metrics
    delivered = m["payload_error_final_m"] <= DELIVERY_TOLERANCE and not flown.collided
    echo(_metrics_table(flown, analytic, drift, wall))
    echo(f"\nexpert: delivered within {DELIVERY_TOLERANCE * 100:.0f} cm with no contact: {'YES' if delivered else 'NO'}")
    best = _fly_best(sc, plan, hold, echo)
    if best is not None:
        verdicts = {"expert (cascade PID + swing damper)": delivered, best["controller"]: best["delivered"]}
        winners = [name for name, ok in verdicts.items() if ok]
        echo("delivered: " + (", ".join(winners) if winners else "neither"))
    files = _figures(plan, flown, analytic, sc, out, gif and gl is not None, echo)
    result = {"scenario": sc.name, "plan": {"t_final_s": plan.t_final, "status": plan.status.value,
                                            "verify_ok": getattr(report, "ok", None)},
              "mujoco": m, "analytic": analytic.metrics, "backend_drift": drift, "hold_s": hold,
              "delivered": bool(delivered or (best is not None and best["delivered"])),
              "expert_delivered": bool(delivered), "best": best, "files": sorted(str(f) for f in files)}
    _write_json(out / "metrics.json", result)
    echo(f"\nwrote {len(files) + 2} files to {out.resolve()}/ : {', '.join(sorted(f.name for f in files))}, "
         "plan.npz, metrics.json")
    return result


def _fly_best(sc, plan, hold: float, echo) -> dict | None:
    """The best controller beside the expert: the re-planner (``slung.Replanner``: the plan
    tracker with its integral term, re-planning from the measured state at 10 Hz) in the same
    MuJoCo world, no disturbance; its delivery verdict and figures (None without Gymnasium)."""
    try:
        from slung.learn.tracking.evaluate import fly as fly_controller
        from slung.learn.tracking.evaluate import replan_controller
    except ImportError:  # the environments' extras are not installed
        return None
    echo("\n== re-planner flight (MuJoCo; slung.Replanner: re-plans at 10 Hz, the plan tracker + integral term)")
    result = fly_controller(replan_controller("mujoco"), sc, plan, 0, {"hold": hold})
    echo(f"payload error at the end {result.final_error:.4f} m, max swing {result.peak_swing:.1f} deg, "
         f"{result.termination or 'no contact'}; delivered within {DELIVERY_TOLERANCE * 100:.0f} cm with no contact: "
         f"{'YES' if result.success else 'NO'}")
    return {"controller": "re-planner", "delivered": bool(result.success), "final_error_m": result.final_error,
            "peak_swing_deg": result.peak_swing, "termination": result.termination}


def _get_plan(sc, plan, plan_path, echo):
    import slung
    from slung.planner import Plan

    if plan is None and plan_path is not None:
        plan = Plan.load(plan_path)
    if plan is None:
        echo("\n== planning (CasADi + IPOPT) ...")
        plan = slung.plan(sc)
    echo(plan.summary())
    if not plan.success:
        from slung.errors import SlungError

        raise SlungError(f"the planner did not solve {sc.name}: {plan.message}")
    return plan


def _verify(plan, echo):
    try:
        from slung import verify
    except (ImportError, AttributeError):  # verify is another module's; the demo works without it
        echo("(slung.verify is not available in this build: plan check skipped)")
        return None
    echo("\n== verify (dense re-simulation of the plan and exact clearances)")
    report = verify(plan)
    echo(report.table())
    return report


def _metrics_table(flown, analytic, drift, wall: float) -> str:
    rows = [
        ("payload error at the end (m)", "payload_error_final_m", "{:.4f}"),
        ("payload error at t_N (m)", "payload_error_at_tN_m", "{:.4f}"),
        ("max deviation from planned payload (m)", "tracking_error_max_m", "{:.4f}"),
        ("min cable-obstacle clearance (m)", "min_clearance_m", "{:.4f}"),
        ("min UAV distance (m)", "min_uav_distance_m", "{:.4f}"),
        ("max swing vs planned cables (deg)", "max_swing_deg", "{:.2f}"),
        ("time with a slack cable (s)", "tension_lost_s", "{:.2f}"),
        ("contact", "collision", "{}"),
    ]
    head = f"{'flight metric':<42}{'MuJoCo':>12}{'analytic':>12}"
    lines = [head, "-" * len(head)]
    for label, key, fmt in rows:
        lines.append(f"{label:<42}{fmt.format(flown.metrics[key]):>12}{fmt.format(analytic.metrics[key]):>12}")
    duration = flown.times[-1]
    lines.append(f"{'flight time: t_N + hold (s)':<42}{duration:>12.2f}")
    lines.append(f"{'MuJoCo real-time factor':<42}{duration / wall:>12.1f}")
    lines.append(f"analytic vs MuJoCo payload drift: max {drift['max_m']:.3f} m (at t = {drift['t_max_s']:.2f} s), "
                 f"{drift['at_tN_m']:.3f} m at t_N, {drift['final_m']:.4f} m at the end")
    return "\n".join(lines)


def _figures(plan, flown, analytic, sc, out: Path, gif: bool, echo) -> list[Path]:
    from slung import plot
    from slung.envs.render import write_flight_gif
    from slung.plot.flight import (
        plot_backend_drift,
        plot_flight_paths,
        plot_flight_safety,
        plot_flight_series,
    )

    files = []
    plot_flight_paths(flown, sc, out / "flight_paths.png")
    plot_flight_series(flown, out / "flight_series.png")
    plot_flight_safety(flown, sc, out / "flight_safety.png")
    plot_backend_drift(flown, analytic, out / "backend_drift.png")
    files += [out / n for n in ("flight_paths.png", "flight_series.png", "flight_safety.png", "backend_drift.png")]
    plot.plot_plan(plan, out / "plan.png")
    files.append(out / "plan.png")
    if gif:
        path = write_flight_gif(flown, sc, out / "flight.gif")
        if path is not None:
            files.append(path)
    else:
        echo("no GIF: no OpenGL context (tried MUJOCO_GL=egl and osmesa) or --no-gif")
    return files


def _write_json(path: Path, data: dict) -> None:
    from slung.infra.atomic import atomic_write_text

    atomic_write_text(path, json.dumps(data, indent=2, default=float) + "\n")
