"""Model cards of tracking policies: ``NAME.md`` (and ``NAME-curves.png``) beside ``NAME.pt``.

The card says what the policy is and acts in, the data or environment it was trained on, the
command, seed and hyperparameters, the training time on this 2-core machine, the training
curve (from ``card["curves"]``) and the metrics (``card["metrics_markdown"]`` written by the
evaluation, else ``card["metrics"]``, else a note on how to evaluate it).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from slung.infra.atomic import atomic_write_text
from slung.plot.common import save_figure

CURVE_ROWS = 12  # rows of the curve table in the card (the plot has every point)


def write_tracking_card(tp, path: str | Path, plot: bool = True) -> Path:
    """Write ``<path stem>.md`` (and, with ``plot`` and a curve, ``<stem>-curves.png``) for the
    :class:`~slung.learn.tracking.policy.TrackingPolicy` ``tp`` saved at ``path``."""
    path = Path(path)
    c = tp.card
    figure = _plot_curves(c.get("curves") or {}, path.with_name(f"{path.stem}-curves.png")) if plot else None
    kind = "one shared per-UAV policy (PettingZoo env, each UAV its own observation)" if tp.multiagent \
        else "centralised (Gymnasium env, one policy flies all UAVs)"
    lines = [f"# {path.stem}", "",
             f"Learned tracking policy ({_ALGO_NAMES.get(tp.algo, tp.algo)}), {kind}: "
             f"observation {tp.obs_size}, action {tp.act_size} in [-1, 1]. "
             "Load with `slung.policies.load(\"" + path.stem + "\")` (a `slung.learn.tracking.policy.TrackingPolicy`).",
             "", "## Environment",
             f"- acts in: `{json.dumps(tp.env_kwargs, sort_keys=True)}`",
             f"- network: `{json.dumps(tp.net, sort_keys=True)}` (input normalised by fixed statistics)",
             f"- make it: {_MAKE_ENV[bool(tp.multiagent)]}"]
    if c.get("train_env"):
        lines.append(f"- trained with env options: `{json.dumps(c['train_env'], sort_keys=True, default=str)}`")
    for key, change in (c.get("deployed_with") or {}).items():
        lines.append(f"- flown with `{key}` = {change['flown']} where it was trained with {change['trained']}")
    lines += ["", "## Data", _bullets(c.get("data", {})), "", "## Command", f"`{c.get('command', '')}`", "",
              "## Training (2-core machine, CPU torch, 1 thread)",
              f"- seed {c.get('seed', '?')}, train time {_seconds(c.get('train_seconds'))}"]
    if c.get("speed"):
        lines.append(f"- speed: {c['speed']}")
    lines += [_bullets(c.get("hyperparameters", {}), prefix="hyperparameter "), "", "## Training curve",
              _curve_table(c.get("curves") or {})]
    if figure is not None:
        lines.append(f"\n![training curve]({figure.name})")
    if c.get("eval_curves"):
        expert = (c.get("metrics") or {}).get("expert_eval")
        lines += ["", "## Evaluation during training",
                  "The deterministic policy on the same fixed (scenario, seed) episodes of the training env "
                  "at each point" + (f"; the expert on them: `{json.dumps(expert)}`." if expert else "."),
                  "", _curve_table(c["eval_curves"])]
        eval_figure = _plot_curves(c["eval_curves"], path.with_name(f"{path.stem}-eval.png")) if plot else None
        if eval_figure is not None:
            lines.append(f"\n![evaluation during training]({eval_figure.name})")
    lines += ["", "## Metrics", _metrics(c, path.stem), ""]
    out = path.with_suffix(".md")
    atomic_write_text(out, "\n".join(lines))
    return out


# how to make the env the policy acts in; the module form of the id works in worker processes
# (SubprocVecEnv, AsyncVectorEnv), which Gymnasium 1.x gives no plugin entry points to find slung by
_MAKE_ENV = {
    False: "`policy.make_env(...)`, or in another process (`SubprocVecEnv`, `AsyncVectorEnv`) "
           "`gymnasium.make(\"slung:slung/Track-v0\", **options)` with the options above (the `module:id` form "
           "imports slung in a worker that has not: Gymnasium 1.x loads no plugin entry points)",
    True: "`policy.make_env(...)` (a `slung.envs.parallel_env` with the options above, one agent per UAV)",
}

_ALGO_NAMES = {"bc": "behaviour cloning of the expert", "ppo": "PPO fine-tuning (stable-baselines3)",
               "dagger": "DAgger with the re-planner as the expert (slung.learn.tracking.dagger)"}


def _seconds(value: Any) -> str:
    return "?" if value is None else f"{float(value):.0f} s ({float(value) / 60:.1f} min)"


def _bullets(d: dict[str, Any], prefix: str = "") -> str:
    if not d:
        return "- (none recorded)"
    return "\n".join(f"- {prefix}{k}: `{json.dumps(v, default=str)}`" for k, v in d.items())


def _curve_table(curves: dict[str, list]) -> str:
    """The curve as a Markdown table, at most :data:`CURVE_ROWS` evenly spaced rows."""
    keys = [k for k, v in curves.items() if isinstance(v, list) and v]
    if not keys:
        return "(no curve recorded)"
    length = min(len(curves[k]) for k in keys)
    rows = sorted({round(i * (length - 1) / max(CURVE_ROWS - 1, 1)) for i in range(CURVE_ROWS)}) if length > 1 else [0]
    head = "| " + " | ".join(keys) + " |\n|" + "---|" * len(keys)
    body = ["| " + " | ".join(_fmt(curves[k][r]) for k in keys) + " |" for r in rows]
    return "\n".join([head, *body])


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _metrics(c: dict[str, Any], stem: str) -> str:
    if c.get("metrics_markdown"):
        return c["metrics_markdown"]
    text = _bullets(c["metrics"]) if c.get("metrics") else ""
    note = (f"Held-out evaluation: `slung evaluate tracking --policy {stem} --suite forest-3uav "
            "--split test` (not run yet).")
    return f"{text}\n\n{note}" if text else note


def evaluation_markdown(paths, controllers) -> str:
    """The card's metrics from ``slung evaluate tracking --json`` files ``paths``: their commands
    and one table of ``controllers`` (names of their rows, in that order; the policy and the
    controllers it is compared with), which must have flown the same (scenario, seed) episodes."""
    from slung.errors import SlungError
    from slung.learn.tracking.evaluate import read_json, summarise, table

    rows, metas = [], []
    for path in paths:
        results, meta = read_json(path)
        rows += results
        metas.append(meta)
    chosen = [r for name in controllers for r in rows if r.controller == name]
    missing = [name for name in controllers if not any(r.controller == name for r in chosen)]
    if missing:
        raise SlungError(f"no rows of {', '.join(missing)} in {', '.join(map(str, paths))}")
    episodes = {name: sorted((r.index, r.seed) for r in chosen if r.controller == name) for name in controllers}
    if len({tuple(v) for v in episodes.values()}) != 1:
        raise SlungError("the controllers did not fly the same episodes")
    first = metas[0]
    where = (f"{first.get('suite')} {first.get('split')} split, {len(first.get('scenarios', []))} scenarios x "
             f"{first.get('seeds')} seeds, {first.get('backend')}, options `{json.dumps(first.get('options', {}), sort_keys=True)}`")
    commands = "; ".join(f"`{m.get('command', '')}`" for m in metas)
    return "\n".join([f"Held-out evaluation ({commands}; {where}), on the same episodes:", "",
                      table(summarise(chosen))])


def _plot_curves(curves: dict[str, list], path: Path) -> Path | None:
    """Training curve figure: every curve against the first key (steps or epochs)."""
    keys = [k for k, v in curves.items() if isinstance(v, list) and len(v) > 1]
    if len(keys) < 2:
        return None
    from matplotlib.figure import Figure


    x_key, ys = keys[0], keys[1:]
    fig = Figure(figsize=(3.2 * len(ys), 2.8), layout="constrained")
    for ax, key in zip(fig.subplots(1, len(ys), squeeze=False)[0], ys):
        n = min(len(curves[x_key]), len(curves[key]))
        y = np.asarray(curves[key][:n], dtype=float)
        ax.plot(curves[x_key][:n], y, marker=".", markersize=3)
        finite = y[np.isfinite(y)]
        if finite.size and finite.min() > 0 and finite.max() > 10 * finite.min():
            ax.set_yscale("log")  # losses fall by decades
        ax.set_xlabel(x_key)
        ax.set_title(key, fontsize=9)
        ax.grid(alpha=0.3)
    return save_figure(fig, path)
