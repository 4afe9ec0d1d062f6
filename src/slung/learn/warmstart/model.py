"""Learned warm starts for the planner: train on expert solutions, predict a full primal-dual
initial point for a new scenario, save/load as one small ``.pt`` file.

    model = train_warmstart(load_solutions("data/forest-3uav-train"))
    guess = model.guess(scenario)                  # primal + dual, for slung.plan(initial_guess=)
    primal = model.guess(scenario, duals=False)    # t_final, states, controls only
    model.save("policies/warmstart-forest-3uav.pt"); WarmStartModel.load(path)

A prediction is assembled in the planner's own NLP layout (:mod:`slung.learn.warmstart.layout`): the
obstacles the NLP keeps are chosen from the *predicted* trajectory exactly as the planner
chooses them from any guess (:func:`slung.planner.solve.choose_obstacles`), and the OBCA
multipliers of each kept (node, obstacle, cuboid) come from :class:`~slung.learn.warmstart.nets.TripleNet`.
The file also holds a nearest-neighbour bank (the training trajectories as residuals from
their cold guesses, float16) for the baseline in :mod:`slung.learn.warmstart.neighbour`.
"""

from __future__ import annotations

import io
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from slung.errors import SlungError, ValidationError
from slung.infra.atomic import atomic_write_bytes
from slung.learn.torch_files import read_torch_file
from slung.learn.warmstart import features
from slung.learn.warmstart.layout import Canonical, Layout
from slung.learn.warmstart.library import dual_bank
from slung.learn.warmstart.neighbour import retrieval_keys
from slung.learn.warmstart.nets import TrajectoryNet, TripleNet
from slung.learn.warmstart.targets import (
    LEGACY_ANGLE_RATE_ROWS,
    PlannerSetup,
    Targets,
    cold_base,
    layout_for,
    primal_guess,
)
from slung.learn.warmstart.training import FitConfig, FitResult, evaluate_loss, fit
from slung.model.dynamics import Model
from slung.planner.inputs import end_accelerations
from slung.planner.options import check_options
from slung.planner.solve import choose_obstacles
from slung.planner.transcription import stage_accelerations

FORMAT = "slung-warmstart"
FORMAT_VERSION = 1


@dataclass
class WarmStartModel:
    """Trained networks plus everything needed to turn their output into a planner guess."""

    trajectory: TrajectoryNet
    triple: TripleNet
    layout: Layout
    setup: PlannerSetup
    bank: dict[str, torch.Tensor]
    card: dict[str, Any]

    # ---- prediction --------------------------------------------------------------------------
    def check_scenario(self, scenario) -> None:
        """Raise :class:`ValidationError` if ``scenario`` has another problem layout."""
        lay = layout_for(scenario, self.setup)
        if lay.n != self.layout.n:
            raise ValidationError("scenario.system.n", f"this model was trained for n = {self.layout.n} "
                                                       f"UAVs, the scenario has {lay.n}")
        if (lay.n_obstacles, lay.rows) != (self.layout.n_obstacles, self.layout.rows):
            raise ValidationError("scenario.obstacles", f"this model expects {self.layout.n_obstacles} "
                                                        f"obstacles with {self.layout.rows} rows each, got "
                                                        f"{lay.n_obstacles} with {lay.rows}")
        if lay != self.layout:  # same family, but the planner's NLP has changed since training
            ours, now = asdict(self.layout), asdict(lay)
            diff = ", ".join(f"{k} {ours[k]} -> {now[k]}" for k in ours if ours[k] != now[k])
            raise ValidationError("model.layout", f"the planner's NLP differs from the one this model "
                                                  f"was trained for ({diff}); retrain the model")

    def planner_kwargs(self) -> dict[str, Any]:
        """``nodes``, ``integrator``, ``collision`` and ``options`` to plan with (as trained)."""
        return {"nodes": self.setup.nodes, "integrator": self.setup.integrator, "collision": "dual",
                "options": dict(self.setup.options)}

    def predict_canonical(self, scenario, *, consistent_accelerations: bool = False) -> Canonical:
        """The predicted NLP point in scenario-indexed form (all K obstacles' triples).

        With ``consistent_accelerations`` the stage and interval-end accelerations are not the
        network's but the model's own at the predicted states and controls, so the equations
        of motion hold exactly at the guess and only the shooting defects remain."""
        self.check_scenario(scenario)
        lay = self.layout
        F, G = lay.w_fixed, lay.g_fixed
        with torch.no_grad():
            g = torch.as_tensor(features.global_inputs(scenario), dtype=torch.float32)[None]
            o = torch.as_tensor(features.obstacle_inputs(scenario), dtype=torch.float32)[None]
            y = self.trajectory.out.inverse(self.trajectory(g, o))[0].double().numpy()
        x_fixed = cold_base(scenario, lay) + y[:F]
        primal = primal_guess(scenario, lay, x_fixed)
        x_fixed[0] = primal["t_final"]
        x_fixed[lay.ix: lay.iu] = primal["states"].reshape(-1)
        if consistent_accelerations:
            x_fixed[lay.ia:] = self.accelerations(scenario, primal)
        x_tri, lam_x_tri, lam_g_tri = self.predict_triples(scenario, primal["states"])
        return Canonical(x_fixed, y[F + G:], y[F: F + G], x_tri, lam_x_tri, lam_g_tri,
                         np.ones(len(scenario.obstacles), bool))

    def predict_triples(self, scenario, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """OBCA multipliers ``z`` (T, K, n, P) (>= 0), their bound multipliers (T, K, n, P)
        (<= 0) and the multipliers of their constraints (T, K, n, g_per_triple) of every
        (interior node, obstacle, cuboid) at the node states ``states`` (N+1, nx)."""
        tri = features.triple_inputs(scenario, states)
        T, K, n = tri.shape[:3]
        with torch.no_grad():
            predicted = self.triple.out.inverse(self.triple(torch.as_tensor(tri.reshape(-1, tri.shape[-1]),
                                                                            dtype=torch.float32)))
        z = predicted.double().numpy().reshape(T, K, n, -1)
        P = self.layout.per_triple
        return np.maximum(z[..., :P], 0.0), np.minimum(z[..., P: 2 * P], 0.0), z[..., 2 * P:]

    def accelerations(self, scenario, primal: dict[str, Any]) -> np.ndarray:
        """The model's stage then interval-end accelerations (flattened as in ``w``) at the
        states and under the controls of ``primal`` (``t_final``, ``states``, ``controls``)."""
        states, controls = primal["states"], primal["controls"]
        stages = stage_accelerations(Model(scenario.system), states[:-1], controls,
                                     primal["t_final"] / self.setup.nodes, self.setup.integrator, self.setup.steps)
        return np.concatenate([stages.reshape(-1), end_accelerations(scenario, primal).reshape(-1)])

    def guess(self, scenario, *, duals: bool = True, consistent_accelerations: bool = False) -> dict[str, Any]:
        """An ``initial_guess`` for :func:`slung.plan` (with :meth:`planner_kwargs`).

        Returns ``t_final`` (s), ``states`` (N+1, nx), ``controls`` (N, nu) and, with ``duals``,
        the planner's solver vectors ``x`` / ``lam_x`` (nw,), ``lam_g`` (ng,) and
        ``kept_obstacles`` for the NLP the planner will build from this guess.
        """
        canon = self.predict_canonical(scenario, consistent_accelerations=consistent_accelerations)
        out = primal_guess(scenario, self.layout, canon.x_fixed)
        if not duals:
            return out

        kept = choose_obstacles(scenario, out, check_options(self.setup.options), "dual")
        out.update(self.layout.assemble(canon, kept))
        return out

    # ---- persistence --------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write the model atomically (temporary file + rename)."""
        path = Path(path)
        blob = {
            "format": FORMAT, "version": FORMAT_VERSION,
            "layout": self.layout.to_dict(),
            "setup": self.setup.to_dict(),
            "trajectory": {"config": self.trajectory.config, "state": _half(self.trajectory.state_dict())},
            "triple": {"config": self.triple.config, "state": _half(self.triple.state_dict())},
            "bank": self.bank, "card": self.card,
        }
        buf = io.BytesIO()
        torch.save(blob, buf)
        return atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | os.PathLike) -> WarmStartModel:
        """Read a model file; any unreadable, foreign or inconsistent file raises
        :class:`SlungError` naming the file and what is wrong."""
        path = Path(path)
        blob = read_torch_file(path, "warm-start model file")
        if not isinstance(blob, dict) or blob.get("format") != FORMAT:
            raise SlungError(f"{path}: not a slung warm-start model (format {blob.get('format') if isinstance(blob, dict) else type(blob).__name__!r})")
        if blob.get("version") != FORMAT_VERSION:
            raise SlungError(f"{path}: model format version {blob.get('version')!r}, this slung reads {FORMAT_VERSION}")
        try:
            layout = Layout(**blob["layout"])
            setup = PlannerSetup(**blob["setup"])
            # models saved before the option existed were trained on the NLP with the rows
            setup.options.setdefault("angle_rate_rows", LEGACY_ANGLE_RATE_ROWS)
            traj = TrajectoryNet(**blob["trajectory"]["config"])
            traj.load_state_dict(_full(blob["trajectory"]["state"]))
            tri = TripleNet(**blob["triple"]["config"])
            tri.load_state_dict(_full(blob["triple"]["state"]))
            expected = layout.w_fixed * 2 + layout.g_fixed
            if traj.config["d_out"] != expected or tri.config["d_out"] != 2 * layout.per_triple + layout.g_per_triple:
                raise SlungError("network output sizes do not match the stored NLP layout")
            bank, card = dict(blob.get("bank", {})), dict(blob.get("card", {}))
        except (KeyError, TypeError, ValueError, RuntimeError, SlungError) as exc:
            raise SlungError(f"{path}: inconsistent warm-start model ({type(exc).__name__}: {exc})") from exc
        traj.eval()
        tri.eval()
        return cls(traj, tri, layout, setup, bank, card)


def _half(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    # weights in float16 halve the file; normaliser statistics stay float32 (they set the scale)
    return {k: v.half() if v.is_floating_point() and k.split(".")[-1] not in ("mean", "std") else v
            for k, v in state.items()}


def _full(state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k: v.float() if v.is_floating_point() else v for k, v in state.items()}


# ---- training ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrainReport:
    trajectory: FitResult
    triple: FitResult
    n_train: int
    n_val: int
    n_triples: int


def _mse(net, batch):
    *inputs, target = batch
    return torch.mean((net(*inputs) - target) ** 2)


def train_warmstart(targets: Targets, layout: Layout, setup: PlannerSetup, *, seed: int = 0,
                    val_fraction: float = 0.1, trajectory_fit: FitConfig | None = None,
                    triple_fit: FitConfig | None = None, progress: bool = True,
                    hidden: int = 256, rank: int = 64) -> tuple[WarmStartModel, TrainReport]:
    """Fit both networks on ``targets`` with a validation split by scenario (seeded).

    Symmetric images (``targets.image``) of a training scenario train the trajectory net
    beside it; the validation loss is measured on the validation scenarios themselves."""
    torch.manual_seed(seed)
    originals = targets.originals
    R = len(originals)
    if R < 4:
        raise SlungError(f"need at least 4 solved scenarios to train (with a validation split), got {R}")
    order = originals[np.random.default_rng(seed).permutation(R)]
    n_val = max(1, int(round(val_fraction * R)))
    val_rows = np.sort(order[:n_val])
    train_rows = targets.rows_from(np.sort(order[n_val:]))
    f32 = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731

    traj = TrajectoryNet(targets.global_x.shape[1], targets.obstacle_x.shape[2], targets.fixed_y.shape[1],
                         hidden=hidden, rank=rank)
    traj.in_global.fit(targets.global_x[train_rows])
    traj.in_obstacle.fit(targets.obstacle_x[train_rows].reshape(-1, targets.obstacle_x.shape[2]))
    F, G = layout.w_fixed, layout.g_fixed
    nxf = layout.iu - layout.ix
    nuf = layout.nu * layout.nodes
    # blocks: t_N, states, controls, the rest of w (accelerations), lam_g, lam_x, each floored
    # on its own scale
    traj.out.fit(targets.fixed_y[train_rows], blocks=[layout.ix, nxf, nuf, F - layout.iu - nuf, G, F])
    norm_y = traj.out(f32(targets.fixed_y))
    data = [f32(targets.global_x), f32(targets.obstacle_x), norm_y]
    r_traj = fit(traj, _mse, [d[train_rows] for d in data], [d[val_rows] for d in data],
                 trajectory_fit or FitConfig(), seed=seed, desc="trajectory net", progress=progress)

    in_val = np.isin(targets.triple_row, val_rows)
    tri = TripleNet(targets.triple_x.shape[1], targets.triple_y.shape[1])
    tri.inp.fit(targets.triple_x[~in_val])
    P = layout.per_triple
    tri.out.fit(targets.triple_y[~in_val], blocks=[P, P, layout.g_per_triple])
    tdata = [f32(targets.triple_x), tri.out(f32(targets.triple_y))]
    train_mask, val_mask = torch.as_tensor(~in_val), torch.as_tensor(in_val)
    r_tri = fit(tri, _mse, [d[train_mask] for d in tdata], [d[val_mask] for d in tdata],
                triple_fit or FitConfig(max_epochs=60, batch_size=1024, lr=2e-3, patience=8),
                seed=seed, desc="triple net", progress=progress)

    bank = neighbour_bank(targets, layout)
    n_train = int(R - n_val)
    card = {"n_train": n_train, "n_val": int(n_val), "n_triples": int(len(targets.triple_x)),
            "trajectory_rows": int(len(train_rows)),
            "trajectory": r_traj.__dict__, "triple": r_tri.__dict__, "seed": seed,
            "val_rows": [int(targets.scenario_ids[r]) for r in val_rows], "dual_rank": int(len(bank["dual_basis"]))}
    model = WarmStartModel(traj, tri, layout, setup, bank, card)
    return model, TrainReport(r_traj, r_tri, n_train, int(n_val), int(len(targets.triple_x)))


def neighbour_bank(targets: Targets, layout: Layout) -> dict[str, torch.Tensor]:
    """Retrieval keys, primal residuals and (compressed) obstacle-free multipliers of the
    training scenarios, for the nearest-neighbour baseline and the library warm start."""
    rows = targets.originals  # the library holds solved scenarios only, not their images
    keys = retrieval_keys(targets.global_x[rows], targets.obstacle_x[rows])
    return {"keys": torch.as_tensor(keys, dtype=torch.float32),
            "residual": torch.as_tensor(targets.fixed_y[rows, : layout.ia], dtype=torch.float16),  # t_N, x, u
            "scenario_ids": torch.as_tensor(targets.scenario_ids[rows], dtype=torch.int64),
            **dual_bank(targets.fixed_y[rows, layout.w_fixed:])}


def validation_losses(model: WarmStartModel, targets: Targets) -> dict[str, float]:
    """Normalised MSE of both networks on ``targets`` (e.g. a held-out set)."""
    f32 = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
    traj = evaluate_loss(model.trajectory, _mse, [f32(targets.global_x), f32(targets.obstacle_x),
                                                  model.trajectory.out(f32(targets.fixed_y))])
    tri = evaluate_loss(model.triple, _mse, [f32(targets.triple_x), model.triple.out(f32(targets.triple_y))])
    return {"trajectory_mse": traj, "triple_mse": tri}


def file_size_mb(path: str | os.PathLike) -> float:
    return math.ceil(Path(path).stat().st_size / 1e4) / 100
