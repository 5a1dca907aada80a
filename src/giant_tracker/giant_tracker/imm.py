"""Interacting Multiple Model (IMM) estimator over two motion modes of :mod:`.kalman`.

Robots mostly drive steadily and now and then brake, start or swerve within a step or two
(the simulator, like many base controllers, has no acceleration limit). One Kalman filter
must choose: a small process noise averages the LiDAR noise (3.5 % of range, i.e. several
centimetres at 2-3 m) into a steady velocity but lags behind a stop by a second; a large one
follows the stop but turns range noise into velocity noise. The IMM (Blom and Bar-Shalom,
1988) runs a "steady" and a "manoeuvre" mode side by side, weighs them by how well each
predicted the measurement, and mixes them every step: quiet output while the robot cruises,
prompt reaction when it brakes.

Arrays: T tracks x M modes: states (T, M, 5), covariances (T, M, 5, 5), mode probabilities
(T, M). Mode Markov matrix ``trans[i, j]`` = P(mode j next | mode i now).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from giant_tracker import kalman
from giant_tracker.kalman import NX
from giant_tracker.params import KalmanParams


@dataclass(frozen=True)
class IMMModel:
    """The modes' process noises (M, 5, 5) for one step length, and the Markov matrix."""

    Q: np.ndarray
    trans: np.ndarray
    omega_max: float


def model(p: KalmanParams, dt: float) -> IMMModel:
    """Steady and manoeuvre modes from the parameters, for steps of ``dt`` seconds."""
    Q = np.stack([kalman.process_noise(dt, p.accel_sigma, p.omega_accel_sigma),
                  kalman.process_noise(dt, p.manoeuvre_accel_sigma,
                                       p.manoeuvre_omega_accel_sigma)])
    trans = np.array([[1.0 - p.p_manoeuvre_start, p.p_manoeuvre_start],
                      [p.p_manoeuvre_end, 1.0 - p.p_manoeuvre_end]])
    return IMMModel(Q, trans, p.omega_max)


def _mode_sum(a: np.ndarray) -> np.ndarray:
    """Sum over the modes (axis 1) of per-mode terms, added in turn as the
    ``np.einsum`` contractions of the IMM equations add them: with two modes, einsum's
    generic loop costs several times the arithmetic."""
    out = a[:, 0]
    for m in range(1, a.shape[1]):
        out = out + a[:, m]
    return out


def _outer(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The outer products ``a[..., :, None] * b[..., None, :]`` (T, ..., 5, 5) of two
    (T, ..., 5) stacks, computed with the track axis innermost and returned as a view in
    the usual order: with the state axes innermost, numpy's loop would run five elements
    at a time."""
    nd = a.ndim
    lead = (*range(1, nd), 0)
    at, bt = a.transpose(lead).copy(), b.transpose(lead).copy()   # (..., 5, T)
    return (at[..., :, None, :] * bt[..., None, :, :]).transpose(nd, *range(nd))


def combine(xm: np.ndarray, Pm: np.ndarray, mu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Moment-matched single Gaussian (T, 5), (T, 5, 5) of the mode mixture."""
    x = _mode_sum(mu[:, :, None] * xm)
    d = xm - x[:, None, :]
    P = _mode_sum(mu[:, :, None, None] * (Pm + _outer(d, d)))
    return x, P


def predict(xm: np.ndarray, Pm: np.ndarray, mu: np.ndarray, dt: float, m: IMMModel
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interaction (mixing) then per-mode prediction; returns predicted (xm, Pm, mu)."""
    t, nm = mu.shape
    if t == 0 or dt <= 0.0:
        return xm, Pm, mu
    c = mu @ m.trans                                   # (T, M) predicted mode probabilities
    w = mu[:, :, None] * m.trans[None] / np.maximum(c[:, None, :], 1e-300)  # w[t, i, j]
    x0 = _mode_sum(w[..., None] * xm[:, :, None, :])   # (T, j, 5): mode j's mixed start
    d = xm[:, :, None, :] - x0[:, None, :, :]           # (T, i, j, 5)
    wd = w[..., None] * d
    P0 = _mode_sum(w[..., None, None] * Pm[:, :, None]) + _mode_sum(_outer(wd, d))
    xp, Pp = kalman.predict(x0, P0, dt, m.Q, m.omega_max)
    return xp, Pp, c


def update(xm: np.ndarray, Pm: np.ndarray, mu: np.ndarray, z: np.ndarray, R: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-mode Kalman update with one measurement per track (z (K, 2), R (K, 2, 2)) and the
    mode probabilities re-weighted by each mode's measurement likelihood."""
    k, nm = mu.shape
    if k == 0:
        return xm, Pm, mu
    zz = z.repeat(nm, axis=0)
    RR = R.repeat(nm, axis=0)
    xf, Pf = xm.reshape(-1, NX), Pm.reshape(-1, NX, NX)
    S = Pf[:, :2, :2] + RR
    nu = zz - xf[:, :2]
    Si, det = kalman.inv2_det(S)
    d2 = kalman.quad2(nu, Si)
    loglik = (-0.5 * d2 - 0.5 * np.log(np.maximum(det, 1e-300))).reshape(k, nm)
    loglik -= loglik.max(axis=1, keepdims=True)
    post = mu * np.exp(loglik)
    post /= np.maximum(post.sum(axis=1, keepdims=True), 1e-300)
    xn, Pn = kalman.update(xf, Pf, zz, RR, Si)
    return xn.reshape(k, nm, NX), Pn.reshape(k, nm, NX, NX), post


def initial(x: np.ndarray, P: np.ndarray, nm: int = 2
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every mode starts from the same (x, P), with equal probability."""
    k = len(x)
    xm = x[:, None].repeat(nm, axis=1)
    Pm = P[:, None].repeat(nm, axis=1)
    return xm, Pm, np.full((k, nm), 1.0 / nm)
