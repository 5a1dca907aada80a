"""Constant-velocity rigid-body model with linear and angular velocity, as a batched EKF.

State per track: ``x, y, vx, vy, omega`` in the world frame. Over a step the velocity vector
turns by ``omega * dt`` (the coordinated-turn model), so a differential-drive robot, whose
velocity always points along its heading, has ``omega`` equal to its yaw rate -- the
angular velocity of the rigid body that a LiDAR cannot observe directly on a disc. With
``omega = 0`` the model is the plain constant-velocity model, and it stays well defined at
zero speed (where omega is simply unobservable and keeps its prior).

Every function works on a stack of T tracks at once ((T, 5) states, (T, 5, 5)
covariances) so that a scan costs a handful of numpy calls however many tracks exist.
"""

from __future__ import annotations

import numpy as np

from giant_tracker.vec import clip

NX = 5
H = np.zeros((2, NX))
H[0, 0] = H[1, 1] = 1.0
_EYE = np.eye(NX)


def _turn_terms(w: np.ndarray, dt: float) -> tuple[np.ndarray, ...]:
    """sin(w dt)/w, (1 - cos(w dt))/w and their derivatives by w; series near w = 0."""
    a = w * dt
    small = np.abs(a) < 1e-4
    s, c = np.sin(a), np.cos(a)
    one_c, ww = 1.0 - c, w * w
    n_small = int(np.count_nonzero(small))
    # Each entry takes one of the two formulas; when all take the same one, only it is
    # evaluated (the same numbers, a third of the array operations).
    if n_small == 0:
        return s, c, s / w, one_c / w, (dt * c * w - s) / ww, (dt * s * w - one_c) / ww
    series = (dt - ww * dt ** 3 / 6.0, a * dt / 2.0, -w * dt ** 3 / 3.0,
              dt * dt / 2.0 - ww * dt ** 4 / 8.0)
    if n_small == len(w):
        return (s, c, *series)
    ws = np.where(small, 1.0, w)
    ws2 = ws * ws
    f = np.where(small, series[0], s / ws)
    g = np.where(small, series[1], one_c / ws)
    df = np.where(small, series[2], (dt * c * ws - s) / ws2)
    dg = np.where(small, series[3], (dt * s * ws - one_c) / ws2)
    return s, c, f, g, df, dg


def transition(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Predicted states (T, 5) and Jacobians (T, 5, 5) after ``dt`` seconds."""
    px, py, vx, vy, w = x.T
    s, c, f, g, df, dg = _turn_terms(w, dt)
    out = np.empty_like(x)
    out[:, 0] = px + f * vx - g * vy
    out[:, 1] = py + g * vx + f * vy
    out[:, 2] = c * vx - s * vy
    out[:, 3] = s * vx + c * vy
    out[:, 4] = w
    F = np.zeros((len(x), NX, NX))
    F[:, 0, 0] = F[:, 1, 1] = F[:, 4, 4] = 1.0
    F[:, 0, 2], F[:, 0, 3], F[:, 0, 4] = f, -g, df * vx - dg * vy
    F[:, 1, 2], F[:, 1, 3], F[:, 1, 4] = g, f, dg * vx + df * vy
    F[:, 2, 2], F[:, 2, 3], F[:, 2, 4] = c, -s, dt * (-s * vx - c * vy)
    F[:, 3, 2], F[:, 3, 3], F[:, 3, 4] = s, c, dt * (c * vx - s * vy)
    return out, F


def process_noise(dt: float, accel_sigma: float, omega_accel_sigma: float) -> np.ndarray:
    """Q (5, 5): white-noise acceleration on each axis, white-noise angular acceleration."""
    qa = accel_sigma ** 2
    Q = np.zeros((NX, NX))
    for i in (0, 1):
        Q[i, i] = qa * dt ** 3 / 3.0
        Q[i, i + 2] = Q[i + 2, i] = qa * dt ** 2 / 2.0
        Q[i + 2, i + 2] = qa * dt
    Q[4, 4] = omega_accel_sigma ** 2 * dt
    return Q


def predict(x: np.ndarray, P: np.ndarray, dt: float, Q: np.ndarray, omega_max: float
            ) -> tuple[np.ndarray, np.ndarray]:
    """Propagate states (..., 5) and covariances (..., 5, 5) by ``dt`` with process noise Q
    (broadcast against P: (5, 5), or e.g. (modes, 5, 5) for (tracks, modes, ...) states);
    the turn rate is clipped to +-omega_max."""
    if len(x) == 0 or dt <= 0.0:
        return x, P
    xp, F = transition(x.reshape(-1, NX), dt)
    xp[:, 4] = clip(xp[:, 4], -omega_max, omega_max)
    FP = F @ P.reshape(-1, NX, NX)
    Pp = (FP @ F.transpose(0, 2, 1)).reshape(P.shape) + Q
    return xp.reshape(x.shape), Pp


def inv2(S: np.ndarray) -> np.ndarray:
    """Inverse of a stack of 2x2 matrices (..., 2, 2), closed form."""
    return inv2_det(S)[0]


def inv2_det(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverses (..., 2, 2) and determinants (...) of a stack of 2x2 matrices."""
    a, b, c, d = S[..., 0, 0], S[..., 0, 1], S[..., 1, 0], S[..., 1, 1]
    det = a * d - b * c
    out = np.empty_like(S)
    out[..., 0, 0], out[..., 0, 1] = d / det, -b / det
    out[..., 1, 0], out[..., 1, 1] = -c / det, a / det
    return out, det


def quad2(nu: np.ndarray, A: np.ndarray) -> np.ndarray:
    """nu_k' A_k nu_k (K,) of 2-vectors nu (K, 2) and 2x2 matrices A (K, 2, 2) -- with A the
    inverse innovation covariance, the squared Mahalanobis distance of an innovation nu.
    The terms are summed in the order ``np.einsum("ki,kij,kj->k", ...)`` sums them, without
    the cost of einsum's generic loop."""
    n0, n1 = nu[:, 0], nu[:, 1]
    return (n0 * A[:, 0, 0] * n0 + n0 * A[:, 0, 1] * n1 + n1 * A[:, 1, 0] * n0
            + n1 * A[:, 1, 1] * n1)


def update(x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray,
           S_inv: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Kalman update of K tracks with one position measurement each (Joseph form).

    ``S_inv``: the inverse innovation covariances ``inv2(P[:, :2, :2] + R)`` when the caller
    has them already (the IMM needs them for its mode likelihoods)."""
    if len(x) == 0:
        return x, P
    if S_inv is None:
        S_inv = inv2(P[:, :2, :2] + R)
    K = P[:, :, :2] @ S_inv
    nu = z - x[:, :2]
    xn = x + (K[:, :, 0] * nu[:, 0, None] + K[:, :, 1] * nu[:, 1, None])
    # I - K H: H picks x and y, so K H is K in the first two columns and zeros elsewhere.
    IKH = _EYE[None].repeat(len(x), axis=0)
    IKH[:, :, :2] -= K
    Pn = IKH @ P @ IKH.transpose(0, 2, 1) + K @ R @ K.transpose(0, 2, 1)
    return xn, 0.5 * (Pn + Pn.transpose(0, 2, 1))


def initial(z: np.ndarray, R: np.ndarray, init_vel_sigma: float, init_omega_sigma: float,
            velocity: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """States and covariances of new tracks at positions z (K, 2) with covariances R.

    ``velocity`` (K, 2), when known (e.g. from two scans), seeds the velocity; otherwise it
    starts at zero with the prior ``init_vel_sigma``.
    """
    k = len(z)
    x = np.zeros((k, NX))
    x[:, :2] = z
    if velocity is not None:
        x[:, 2:4] = velocity
    P = np.zeros((k, NX, NX))
    P[:, :2, :2] = R
    P[:, 2, 2] = P[:, 3, 3] = init_vel_sigma ** 2
    P[:, 4, 4] = max(init_omega_sigma, 1e-6) ** 2
    return x, P
