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
        b = len(x)
        lengths = np.clip(x[:, 0].astype(np.int32), 0, self.max_others)
        seq = xn[:, 1 + HOST:].reshape(b, self.max_others, OTHER)
        h = np.zeros((b, HIDDEN), np.float32)
        c = np.zeros((b, HIDDEN), np.float32)
        kernel, bias, fb = w["lstm_kernel"], w["lstm_bias"], np.float32(w["forget_bias"])
        for t in range(int(lengths.max(initial=0))):
            live = lengths > t
            gates = np.concatenate([seq[live, t], h[live]], axis=1) @ kernel + bias
            i, j, f, o = np.split(gates, 4, axis=1)
            c_new = _sigmoid(f + fb) * c[live] + _sigmoid(i) * np.tanh(j)
            h[live] = _sigmoid(o) * np.tanh(c_new)
            c[live] = c_new
        z = np.concatenate([xn[:, 1:1 + HOST], h], axis=1)
        for name in ("layer1", "layer2", "fc1"):
            z = np.maximum(z @ w[f"{name}_kernel"] + w[f"{name}_bias"], 0.0)
        logits = z @ w["policy_kernel"] + w["policy_bias"]
        e = np.exp(logits - logits.max(axis=1, keepdims=True))
        return e / e.sum(axis=1, keepdims=True)


def _sigmoid(a: np.ndarray) -> np.ndarray:
    return (1.0 / (1.0 + np.exp(-a))).astype(np.float32)
