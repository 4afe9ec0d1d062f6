"""An independent derivation of the model, for tests: Newton's law for the payload and every
UAV, with the cable tensions as the constraint forces that keep |xi_i - p| = l_i.

    m_p pdd  = sum_j T_j eta_j - m_p g e3
    m_i xidd = u_i - m_i g e3 - T_i eta_i
    eta_i . (xidd_i - pdd) = -l_i |eta_dot_i|^2           (second derivative of the constraint)

gives an n x n linear system for the tensions; the angle accelerations then follow from
``eta_dd = (xidd - pdd) / l`` and the derivatives of eta with respect to the angles.
"""

from __future__ import annotations

import numpy as np

from slung.model.system import System


def newton_qdd(system: System, q: np.ndarray, qd: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(qdd (nq,), tensions (n,)) for one state, independent of slung.model.dynamics."""
    n, g = system.n, system.g
    m, l, m_p = np.asarray(system.uav_mass), np.asarray(system.cable_length), system.payload_mass
    a, b = q[3::2], q[4::2]
    ad, bd = qd[3::2], qd[4::2]
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    eta = np.stack([ca * cb, sa * cb, sb], axis=1)
    eta_a = np.stack([-sa * cb, ca * cb, 0 * cb], axis=1)
    eta_b = np.stack([-ca * sb, -sa * sb, cb], axis=1)
    eta_aa = np.stack([-ca * cb, -sa * cb, 0 * cb], axis=1)
    eta_ab = np.stack([sa * sb, -ca * sb, 0 * cb], axis=1)
    eta_dot = eta_a * ad[:, None] + eta_b * bd[:, None]
    ui = u.reshape(n, 3)

    lhs = np.diag(1.0 / m) + (eta @ eta.T) / m_p
    rhs = np.einsum("ij,ij->i", eta, ui) / m + l * np.sum(eta_dot**2, axis=1)
    tension = np.linalg.solve(lhs, rhs)

    e3 = np.array([0.0, 0.0, 1.0])
    pdd = (tension[:, None] * eta).sum(axis=0) / m_p - g * e3
    xidd = (ui - tension[:, None] * eta) / m[:, None] - g * e3
    eta_dd = (xidd - pdd) / l[:, None]
    # eta_dd = eta_a add + eta_b bdd + eta_aa ad^2 + 2 eta_ab ad bd - eta bd^2
    rest = eta_aa * ad[:, None] ** 2 + 2 * eta_ab * (ad * bd)[:, None] - eta * bd[:, None] ** 2
    linear = eta_dd - rest
    add = np.einsum("ij,ij->i", linear, eta_a) / cb**2
    bdd = np.einsum("ij,ij->i", linear, eta_b)
    qdd = np.concatenate([pdd, np.stack([add, bdd], axis=1).reshape(-1)])
    return qdd, tension
