"""The integral term on the payload's tracking error, shared by :class:`~slung.Replanner` (and
its ablation without re-plans, "tracker + integral") and the environments' action mode
``"residual-tracker-integral"`` and observation option ``observe_integral``.

Every control step, with e the payload's planned place one step ahead minus its measured place
(m), every UAV's thrust gets ``I`` (3,) N added, with

    I <- clip(I + integral_gain * e * dt, -integral_limit, integral_limit)

updated before it is applied: what no plan knows about (a heavier payload, a longer cable, a
steady wind) is taken out. One update rule, written here once.
"""

from __future__ import annotations

import numpy as np

from slung.infra._reduce import clip

#: N per (m s) of integrated payload error, on every UAV (:attr:`slung.ReplanOptions.integral_gain`)
INTEGRAL_GAIN = 6.0
#: bound (N) of the integral term per axis and UAV (:attr:`slung.ReplanOptions.integral_limit`)
INTEGRAL_LIMIT = 3.0


class PayloadIntegral:
    """The integral terms (B, 3) N of B copies (see the module docstring).

    Args:
        num: B.
        dt: control period (s).
        gain: N per (m s).
        limit: bound (N) per axis.
    """

    def __init__(self, num: int, dt: float, gain: float = INTEGRAL_GAIN, limit: float = INTEGRAL_LIMIT) -> None:
        self.dt, self.gain, self.limit = float(dt), float(gain), float(limit)
        self.value = np.zeros((int(num), 3))

    def reset(self, index=None) -> None:
        """Zero copies ``index`` (all if None)."""
        if index is None:
            self.value[:] = 0.0
        else:
            self.value[np.asarray(index, dtype=int)] = 0.0

    def update(self, error: np.ndarray, where: np.ndarray | None = None) -> np.ndarray:
        """One control step with payload errors ``error`` (B, 3) m (planned minus measured), for
        the copies ``where`` (B,) bool is True (all if None; the others keep their terms);
        returns the new terms (B, 3) N (the array itself, not a copy)."""
        error = np.asarray(error, float).reshape(self.value.shape)
        stepped = clip(self.value + self.gain * error * self.dt, -self.limit, self.limit)
        self.value = stepped if where is None else np.where(np.asarray(where, bool)[:, None], stepped, self.value)
        return self.value
