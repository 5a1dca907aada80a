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


def combine(xm: np.ndarray, Pm: np.ndarray, mu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Moment-matched single Gaussian (T, 5), (T, 5, 5) of the mode mixture."""
    x = np.einsum("tm,tmi->ti", mu, xm)
    d = xm - x[:, None, :]
    P = np.einsum("tm,tmij->tij", mu, Pm + d[..., :, None] * d[..., None, :])
    return x, P


def predict(xm: np.ndarray, Pm: np.ndarray, mu: np.ndarray, dt: float, m: IMMModel
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interaction (mixing) then per-mode prediction; returns predicted (xm, Pm, mu)."""
    t, nm = mu.shape
    if t == 0 or dt <= 0.0:
        return xm, Pm, mu
    c = mu @ m.trans                                   # (T, M) predicted mode probabilities
    w = mu[:, :, None] * m.trans[None] / np.maximum(c[:, None, :], 1e-300)  # w[t, i, j]
    x0 = np.einsum("tij,tik->tjk", w, xm)
    d = xm[:, :, None, :] - x0[:, None, :, :]          # (T, i, j, 5)
    P0 = np.einsum("tij,tikl->tjkl", w, Pm) + np.einsum("tij,tijk,tijl->tjkl", w, d, d)
    Q = np.concatenate([m.Q] * t)  # (T * M, 5, 5): each track's modes in turn
    xp, Pp = kalman.predict(x0.reshape(-1, NX), P0.reshape(-1, NX, NX), dt, Q, m.omega_max)
    return xp.reshape(t, nm, NX), Pp.reshape(t, nm, NX, NX), c


def update(xm: np.ndarray, Pm: np.ndarray, mu: np.ndarray, z: np.ndarray, R: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-mode Kalman update with one measurement per track (z (K, 2), R (K, 2, 2)) and the
    mode probabilities re-weighted by each mode's measurement likelihood."""
    k, nm = mu.shape
    if k == 0:
        return xm, Pm, mu
    zz = np.repeat(z, nm, axis=0)
    RR = np.repeat(R, nm, axis=0)
    xf, Pf = xm.reshape(-1, NX), Pm.reshape(-1, NX, NX)
    S = Pf[:, :2, :2] + RR
    nu = zz - xf[:, :2]
    Si = kalman.inv2(S)
    d2 = np.einsum("ki,kij,kj->k", nu, Si, nu)
    det = S[:, 0, 0] * S[:, 1, 1] - S[:, 0, 1] * S[:, 1, 0]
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
    xm = np.repeat(x[:, None], nm, axis=1)
    Pm = np.repeat(P[:, None], nm, axis=1)
    return xm, Pm, np.full((k, nm), 1.0 / nm)
