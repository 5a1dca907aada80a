"""The GIANT actor and critic networks (torch; used by training and by ``export_onnx``).

Architecture (paper, Fig. 4, with the public code's sizes where it states them):

* static LiDAR encoder -- Conv1D over the current frame only (static structure);
* temporal LiDAR encoder -- Conv1D over the last three frames as channels (motion);
  both: Conv1d(32, k=5, s=2, circular) - ReLU - MaxPool(2) - Conv1d(32, k=3, circular) -
  ReLU - MaxPool(2) - Linear(-> 128) - ReLU. Circular padding because beam 0 and beam 119
  are neighbours on a 360-degree ring;
* neighbour attentive GNN encoder -- a per-node MLP (5 -> 64 -> 64), one masked
  attention message-passing step between the neighbour nodes (node attention), then global
  attentive mean pooling (softmax gate over the real nodes, weighted mean). Padding nodes
  get zero weight everywhere, so the output is independent of the padding and zero
  without nodes;
* the encodings, o_g, o_v and o_gp go through a 256-256 fully connected trunk;
* actor: mean v = sigmoid, w = tanh (v in (0, 1), w in (-1, 1)) and a learned,
  state-independent log standard deviation (a Gaussian policy); critic: the identical
  structure with a scalar value output (separate weights, as in the paper).

Variants: ``no_gp`` drops o_gp from the trunk's input, ``no_gnn`` drops the GNN encoder
(and its inputs). Only this module and ``export`` code import torch; the node runs ONNX.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from giant_local_nav.observation import (
    GOAL_FEATURES,
    NODE_FEATURES,
    OUTPUT_NAME,
    PATH_FEATURES,
    VELOCITY_FEATURES,
    ObservationConfig,
    input_names,
)
from giant_local_nav.variants import check_variant
from torch import nn

_NEG = -1e9  # "minus infinity" for masked logits; exp() of it is exactly 0 in float32


@dataclass(frozen=True)
class NetConfig:
    """Layer sizes; the defaults follow the public code (32 channels, 64-unit nodes, 256 trunk)."""

    conv_channels: int = 32
    lidar_features: int = 128
    node_hidden: int = 64
    attention_dim: int = 16
    trunk: int = 256
    log_std_init: float = -1.0

    def scaled(self, factor: float) -> NetConfig:
        """Every width times ``factor`` (at least 1): a lighter critic costs the PPO update
        less; the value only has to rank states, not drive."""
        if factor == 1.0:
            return self
        w = lambda n: max(1, int(round(n * factor)))  # noqa: E731
        return NetConfig(w(self.conv_channels), w(self.lidar_features), w(self.node_hidden),
                         w(self.attention_dim), w(self.trunk), self.log_std_init)


class MaxPool2x(nn.Module):
    """Max-pool by 2 along the beams, as 2-D pooling of a (B, C, 1, L) view.

    Identical to ``nn.MaxPool1d(2)``; exported this way because onnxruntime's 2-D pooling
    kernel is faster than its 1-D one.
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return nn.functional.max_pool2d(x.unsqueeze(-2), (1, 2)).squeeze(-2)


class LidarEncoder(nn.Module):
    """Conv1D encoder of ``in_frames`` LiDAR frames (B, in_frames, beams) -> (B, features)."""

    def __init__(self, in_frames: int, beams: int, cfg: NetConfig) -> None:
        super().__init__()
        c = cfg.conv_channels
        self.conv = nn.Sequential(
            nn.Conv1d(in_frames, c, kernel_size=5, stride=2, padding=2, padding_mode="circular"),
            nn.ReLU(),
            MaxPool2x(),
            nn.Conv1d(c, c, kernel_size=3, stride=1, padding=1, padding_mode="circular"),
            nn.ReLU(),
            MaxPool2x(),
        )
        conv1 = self.conv[0]
        (k1,), (s1,), (p1,) = conv1.kernel_size, conv1.stride, conv1.padding
        out1 = (beams + 2 * p1 - k1) // s1 + 1
        taps = s1 * torch.arange(out1)[:, None, None] + torch.arange(k1)[None, None, :] - p1
        # flat input index of (output position, frame, tap), wrapped around the ring
        patches = torch.arange(in_frames)[None, :, None] * beams + taps % beams
        self.register_buffer("_patches", patches.reshape(-1), persistent=False)
        self._taps = in_frames * k1
        length = ((beams - 1) // 2 + 1) // 2 // 2
        if length < 1:
            raise ValueError(f"the LiDAR encoder needs >= 4 beams, got {beams}")
        self.fc = nn.Sequential(nn.Flatten(), nn.Linear(c * length, cfg.lidar_features),
                                nn.ReLU())

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        if torch.onnx.is_in_onnx_export():
            return self.fc(self.conv(frames))       # the graph every shipped model has
        return self.fc(self._channels_last(frames))

    def _channels_last(self, frames: torch.Tensor) -> torch.Tensor:
        """``self.conv`` from the same weights in a faster form for torch on CPU, identical
        up to float rounding: the first convolution as one matrix product of the gathered
        input patches (im2col; the circular wrap is in ``_patches``), whose (B, L, C)
        result is already a channels-last (B, C, 1, L) view; then 2-D pooling and the second
        convolution on channels-last tensors, because 1-D and NCL 2-D max-pooling and a
        one-channel convolution are slow in oneDNN."""
        conv1, conv2 = self.conv[0], self.conv[3]
        b, length = frames.shape[0], self._patches.shape[0] // self._taps
        patches = frames.reshape(b, -1)[:, self._patches].view(b * length, self._taps)
        h = torch.addmm(conv1.bias, patches, conv1.weight.reshape(conv1.out_channels, -1).t())
        h = h.view(b, 1, length, conv1.out_channels).permute(0, 3, 1, 2)   # (B, C, 1, L)
        h = nn.functional.max_pool2d(nn.functional.relu(h), (1, 2))
        (p2,) = conv2.padding
        h = torch.cat([h[..., -p2:], h, h[..., :p2]], dim=-1)               # circular
        h = nn.functional.relu(nn.functional.conv2d(h, conv2.weight.unsqueeze(2), conv2.bias))
        return nn.functional.max_pool2d(h, (1, 2)).contiguous()   # (B, C, 1, L): fc flattens


class NeighbourEncoder(nn.Module):
    """Attentive GNN over the neighbour graph: nodes (B, K, 5), mask (B, K) -> (B, hidden).

    One message-passing step on the fully connected neighbour graph: each node attends to
    the real nodes with scaled dot-product attention on small (``attention_dim``) keys and
    adds the attention-weighted neighbour features (residual). Then global attentive mean
    pooling: a learned gate, softmax over the real nodes, weighted mean. Keys and queries
    are narrow and values are the node features themselves because the node count K
    multiplies everything here (16 neighbours x 40 robots per call at run time).
    """

    def __init__(self, cfg: NetConfig) -> None:
        super().__init__()
        h = cfg.node_hidden
        self.node = nn.Sequential(nn.Linear(NODE_FEATURES, h), nn.ReLU(), nn.Linear(h, h),
                                  nn.ReLU())
        self.qk = nn.Linear(h, 2 * cfg.attention_dim)
        self.gate = nn.Linear(h, 1)
        self.scale = 1.0 / math.sqrt(cfg.attention_dim)

    def forward(self, nodes: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        h = self.node(nodes)                                        # (B, K, H)
        q, k = torch.chunk(self.qk(h), 2, dim=-1)
        real = mask > 0.5                                           # (B, K)
        scores = torch.matmul(q, k.transpose(1, 2)) * self.scale    # (B, K, K)
        scores = scores.masked_fill(~real[:, None, :], _NEG)
        h = h + torch.matmul(torch.softmax(scores, dim=-1), h)      # node attention message
        gate = self.gate(h).squeeze(-1).masked_fill(~real, _NEG)    # (B, K)
        weight = torch.softmax(gate, dim=-1) * real.to(h.dtype)
        weight = weight / weight.sum(dim=-1, keepdim=True).clamp_min(1e-12)
        return torch.sum(weight.unsqueeze(-1) * h, dim=1)           # zero without real nodes


class GiantBackbone(nn.Module):
    """Encoders + fully connected trunk shared in structure by the actor and the critic."""

    def __init__(self, variant: str, obs: ObservationConfig, cfg: NetConfig) -> None:
        super().__init__()
        self.variant = check_variant(variant)
        self.inputs = input_names(variant)
        self.static = LidarEncoder(1, obs.beams, cfg)
        self.temporal = LidarEncoder(obs.frames, obs.beams, cfg)
        width = 2 * cfg.lidar_features + GOAL_FEATURES + VELOCITY_FEATURES
        self.gnn = NeighbourEncoder(cfg) if "nodes" in self.inputs else None
        if self.gnn is not None:
            width += cfg.node_hidden
        if "path" in self.inputs:
            width += PATH_FEATURES
        self.trunk = nn.Sequential(nn.Linear(width, cfg.trunk), nn.ReLU(),
                                   nn.Linear(cfg.trunk, cfg.trunk), nn.ReLU())

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        scans = obs["scans"]
        parts = [self.static(scans[:, -1:]), self.temporal(scans), obs["goal"], obs["velocity"]]
        if "path" in self.inputs:
            parts.append(obs["path"])
        if self.gnn is not None:
            parts.append(self.gnn(obs["nodes"], obs["mask"]))
        return self.trunk(torch.cat(parts, dim=-1))


class GaussianActor(nn.Module):
    """Gaussian policy on any backbone: mean (B, 2) with v = sigmoid, w = tanh, and a learned
    state-independent log std (2,). Shared by GIANT and the DRL-Nav baseline, whose papers
    both use these heads; subclasses set ``variant``, ``obs_cfg`` and ``net_cfg`` (export)."""

    variant: str
    obs_cfg: ObservationConfig
    net_cfg: object

    def __init__(self, backbone: nn.Module, width: int, log_std_init: float) -> None:
        super().__init__()
        self.backbone = backbone
        self.head = nn.Linear(width, 2)
        with torch.no_grad():                      # start near-uniform: small initial logits
            self.head.weight.mul_(0.01)
            self.head.bias.zero_()
        self.log_std = nn.Parameter(torch.full((2,), float(log_std_init)))

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        """The deterministic action (the distribution's mean), normalised units."""
        z = self.head(self.backbone(obs))
        return torch.stack([torch.sigmoid(z[:, 0]), torch.tanh(z[:, 1])], dim=-1)

    def distribution(self, obs: dict[str, torch.Tensor]) -> torch.distributions.Normal:
        """The action distribution N(mean, exp(log_std)) (independent v and w)."""
        mean = self(obs)
        return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean))


class ValueCritic(nn.Module):
    """State value V(o) (B,): a linear head on any backbone."""

    def __init__(self, backbone: nn.Module, width: int) -> None:
        super().__init__()
        self.backbone = backbone
        self.head = nn.Linear(width, 1)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.head(self.backbone(obs)).squeeze(-1)


class ActorCriticPair(nn.Module):
    """A PPO pair: ``actor`` and ``critic`` with separate weights (what training drives)."""

    def __init__(self, actor: GaussianActor, critic: ValueCritic) -> None:
        super().__init__()
        self.variant, self.obs_cfg, self.net_cfg = actor.variant, actor.obs_cfg, actor.net_cfg
        self.actor = actor
        self.critic = critic

    def forward(self, obs: dict[str, torch.Tensor]
                ) -> tuple[torch.distributions.Normal, torch.Tensor]:
        """(action distribution, value) for a batch of observations."""
        return self.actor.distribution(obs), self.critic(obs)


class GiantActor(GaussianActor):
    """The GIANT policy: ``GiantBackbone`` + the Gaussian (v, w) heads."""

    def __init__(self, variant: str, obs: ObservationConfig, cfg: NetConfig) -> None:
        super().__init__(GiantBackbone(variant, obs, cfg), cfg.trunk, cfg.log_std_init)
        self.variant, self.obs_cfg, self.net_cfg = variant, obs, cfg


class GiantCritic(ValueCritic):
    """State value V(o) (B,) with the actor's structure."""

    def __init__(self, variant: str, obs: ObservationConfig, cfg: NetConfig) -> None:
        super().__init__(GiantBackbone(variant, obs, cfg), cfg.trunk)


class ActorCritic(ActorCriticPair):
    """The GIANT PPO pair: actor and critic with the same structure and separate weights;
    ``critic`` may give the critic other (smaller) widths than the actor's ``cfg``."""

    def __init__(self, variant: str = "giant", obs: ObservationConfig | None = None,
                 cfg: NetConfig | None = None, critic: NetConfig | None = None) -> None:
        obs = obs or ObservationConfig.default()
        cfg = cfg or NetConfig()
        check_variant(variant)
        super().__init__(GiantActor(variant, obs, cfg), GiantCritic(variant, obs, critic or cfg))


def as_tensors(obs: dict, device: torch.device | str = "cpu") -> dict[str, torch.Tensor]:
    """numpy observation (``observation.build_observation``) -> float32 tensors."""
    return {k: torch.as_tensor(v, dtype=torch.float32, device=device) for k, v in obs.items()}


class _OnnxActor(nn.Module):
    """Positional-input wrapper so the ONNX graph has one named input per observation part."""

    def __init__(self, actor: GaussianActor) -> None:
        super().__init__()
        self.actor = actor
        self.names = tuple(actor.obs_cfg.input_shapes(actor.variant))

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        return self.actor(dict(zip(self.names, inputs, strict=True)))


def example_inputs(obs: ObservationConfig, variant: str, batch: int = 2,
                   neighbours: int = 3, seed: int = 0) -> dict[str, torch.Tensor]:
    """Random, correctly shaped inputs (valid ranges; a few padded nodes)."""
    g = torch.Generator().manual_seed(seed)
    sizes = {"batch": batch, "neighbours": neighbours}
    out = {}
    for name, shape in obs.input_shapes(variant).items():
        dims = [sizes[d] if isinstance(d, str) else d for d in shape]
        out[name] = torch.rand(*dims, generator=g) * 2.0 - 1.0
    out["scans"] = out["scans"].abs()
    if "mask" in out:
        out["mask"] = (torch.rand(batch, neighbours, generator=g) > 0.3).float()
        out["nodes"] = out["nodes"] * out["mask"].unsqueeze(-1)
    return out


def export_onnx(model: ActorCriticPair | GaussianActor, path: str | os.PathLike,
                opset: int = 17) -> Path:
    """Write the actor's deterministic policy to ``path`` as ONNX; returns the path.

    Inputs are named as in ``observation.input_names(variant)`` with a dynamic ``batch``
    axis (and ``neighbours`` for ``nodes``/``mask``); the output is ``action`` (batch, 2),
    the mean action in normalised units. ``metadata_props`` hold ``ObservationConfig.metadata``
    (layout version, beams, field of view, range, frames, horizon, clip, limits, variant) so
    that ``onnx_policy`` rejects a model built for another observation at start-up, plus the
    layer sizes under ``giant.net``. The legacy TorchScript exporter is used: it gives
    dynamic axes without specialising batch 1 and matches torch to ~1e-7. The file is
    written to a temporary name first and then renamed, so a reader never sees half a model.
    """
    import onnx  # export-time dependency only (requirements-dev)

    actor = model.actor if isinstance(model, ActorCriticPair) else model
    variant = actor.variant
    names = list(actor.obs_cfg.input_shapes(variant))   # the variant's input names, in order
    wrapper = _OnnxActor(actor).eval()
    example = example_inputs(actor.obs_cfg, variant)
    axes = {n: {0: "batch"} for n in names}
    if "nodes" in names:
        axes["nodes"] = {0: "batch", 1: "neighbours"}
        axes["mask"] = {0: "batch", 1: "neighbours"}
    axes[OUTPUT_NAME] = {0: "batch"}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        with torch.no_grad(), warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # legacy exporter: on purpose
            torch.onnx.export(wrapper, tuple(example[n] for n in names), tmp, input_names=names,
                              output_names=[OUTPUT_NAME], dynamic_axes=axes,
                              opset_version=opset, dynamo=False, do_constant_folding=True)
        proto = onnx.load(tmp)
        meta = dict(actor.obs_cfg.metadata(variant))
        meta["giant.net"] = json.dumps(asdict(actor.net_cfg), sort_keys=True)
        del proto.metadata_props[:]
        for key, value in sorted(meta.items()):
            entry = proto.metadata_props.add()
            entry.key, entry.value = key, value
        onnx.checker.check_model(proto)
        onnx.save(proto, tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path
