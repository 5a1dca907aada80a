"""GA3C-CADRL's network (IROS18 checkpoint) as a batched numpy forward pass.

The graph, as read from the checkpoint's ``.meta`` (see ``ga3c_checkpoint``):

    X (B, 138) = [n_others, dist_to_goal, heading_ego, pref_speed, radius, 19 x 7 others]
    Xn = (X - obs_mean) / obs_std
    h = LSTM(64) over Xn's others rows 0 .. n_others-1 (X[:, 0] is the sequence length, taken
        UN-normalised), zero state, TF LSTMCell gates [i, j, f, o], forget bias 1.0; the
        final hidden state h (zeros when n_others = 0) is the summary of the other agents
    z = relu(W1 [Xn[:, 1:5], h]); z = relu(W2 z); z = relu(W3 z)  (three FC 256)
    p = softmax(Wp z)  over the 11 discrete actions

The other agents are fed closest LAST (sorted by decreasing distance), so the closest one
has the last word on the LSTM state -- that is how the authors evaluate this checkpoint
(``agent_sorting_method: closest_last`` in gym-collision-avoidance's experiment configs).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

HOST = 4          # dist_to_goal, heading_ego_frame, pref_speed, radius
OTHER = 7         # p_par, p_orth, v_par, v_orth, radius, combined radius, dist to surface
HIDDEN = 64


def default_model_path() -> Path:
    """The converted checkpoint shipped with the package."""
    return Path(__file__).resolve().parents[1] / "models" / "ga3c_cadrl.npz"


@dataclass
class Ga3cNetwork:
    """Weights of the checkpoint; ``probs`` is the forward pass."""

    weights: dict[str, np.ndarray]

    @classmethod
    def load(cls, path: str | Path | None = None) -> Ga3cNetwork:
        """Read the converted .npz; FileNotFoundError / ValueError name the file and key."""
        p = Path(path) if path else default_model_path()
        if not p.is_file():
            raise FileNotFoundError(f"GA3C-CADRL weights not found at {p}; convert them with "
                                    "python -m giant_experiments.baselines.ga3c_checkpoint convert")
        with np.load(p) as z:
            w = {k: z[k] for k in z.files}
        need = ("lstm_kernel", "lstm_bias", "layer1_kernel", "layer1_bias", "layer2_kernel",
                "layer2_bias", "fc1_kernel", "fc1_bias", "policy_kernel", "policy_bias",
                "obs_mean", "obs_std", "forget_bias", "actions")
        missing = [k for k in need if k not in w]
        if missing:
            raise ValueError(f"{p}: not a GA3C-CADRL weights file, missing {missing}")
        return cls(w)

    @property
    def max_others(self) -> int:
        """Other-agent slots of the input (19 for this checkpoint)."""
        return (len(self.weights["obs_mean"]) - 1 - HOST) // OTHER

    @property
    def input_size(self) -> int:
        return len(self.weights["obs_mean"])

    @property
    def actions(self) -> np.ndarray:
        """(11, 2) [speed fraction, heading change rad] in output order."""
        return self.weights["actions"]

    def probs(self, x: np.ndarray) -> np.ndarray:
        """Action probabilities (B, 11) for raw inputs ``x`` (B, 138) (float32 math, as TF)."""
        w = self.weights
        x = np.asarray(x, dtype=np.float32).reshape(-1, self.input_size)
        xn = (x - w["obs_mean"]) / w["obs_std"]
        lengths = np.clip(x[:, 0].astype(np.int32), 0, self.max_others)
        h = self.lstm(xn[:, 1 + HOST:].reshape(len(x), self.max_others, OTHER), lengths)
        z = np.concatenate([xn[:, 1:1 + HOST], h], axis=1)
        for name in ("layer1", "layer2", "fc1"):
            z = np.maximum(z @ w[f"{name}_kernel"] + w[f"{name}_bias"], 0.0)
        logits = z @ w["policy_kernel"] + w["policy_bias"]
        e = np.exp(logits - logits.max(axis=1, keepdims=True))
        return e / e.sum(axis=1, keepdims=True)

    def lstm(self, seq: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """Final hidden state (B, 64) of the LSTM run over ``seq[b, :lengths[b]]`` (B, T, 7)
        from the zero state; zeros where a length is 0.

        All rows step together, one matrix product per step over the rows whose sequence is
        still running, kept in their input order; a row leaves when its sequence ends. Why
        that order and those batches: float32 matrix products round differently with the
        number and position of the rows, and these are the batches the stored reference
        episodes were computed with."""
        w = self.weights
        kernel, bias, fb = w["lstm_kernel"], w["lstm_bias"], np.float32(w["forget_bias"])
        i, j, f, o = (slice(k * HIDDEN, (k + 1) * HIDDEN) for k in range(4))
        out = np.zeros((len(seq), HIDDEN), np.float32)
        steps = int(lengths.max(initial=0))
        rows = np.nonzero(lengths > 0)[0]
        running = lengths[rows, None] > np.arange(steps)             # (rows, T)
        count = running.sum(axis=0)                                  # rows running at each t
        # xh[t, :count[t]] = [x_t, h_t-1] of the rows running at t, in their input order
        xh = np.zeros((steps + 1, len(rows), OTHER + HIDDEN), np.float32)
        xh[:steps, :, :OTHER][np.arange(len(rows)) < count[:, None]] = \
            seq[rows, :steps].transpose(1, 0, 2)[running.T]
        c = np.zeros((len(rows), HIDDEN), np.float32)
        with np.errstate(over="ignore"):                # exp(-a) = inf is sigmoid 0
            for t in range(steps):
                n = count[t]
                gates = xh[t, :n] @ kernel
                gates += bias
                tanh_j = np.tanh(gates[:, j])
                gates[:, f] += fb
                s = _sigmoid_inplace(gates)             # (its j columns are unused)
                c *= s[:, f]
                tanh_j *= s[:, i]
                c += tanh_j
                h = np.multiply(s[:, o], np.tanh(c, out=tanh_j), out=xh[t + 1, :n, OTHER:])
                if t + 1 < steps and count[t + 1] < n:  # these sequences end at t
                    going = lengths[rows] > t + 1
                    out[rows[~going]] = h[~going]
                    rows, c = rows[going], c[going]
                    xh[t + 1, :len(rows), OTHER:] = h[going]
        out[rows] = xh[steps, :len(rows), OTHER:]
        return out


def _sigmoid_inplace(a: np.ndarray) -> np.ndarray:
    """1 / (1 + exp(-a)) of a float32 array, computed in ``a``."""
    np.negative(a, out=a)
    np.exp(a, out=a)
    a += 1.0
    return np.divide(1.0, a, out=a)
