"""The DRL-Nav actor and critic (Long et al. 2018, Fig. 3) in torch, for training and export.

scans (B, 3, 512) -> Conv1D(32, k5, s2) - ReLU -> Conv1D(32, k3, s2) - ReLU -> FC 256 - ReLU
-> concat(local goal (B, 3), velocity (B, 2)) -> FC 128 - ReLU -> heads. The actor's heads
are GIANT's Gaussian ones (``network.GaussianActor``: mean v = sigmoid, w = tanh, learned
state-independent log std), the critic has the same structure with its own weights and a
scalar value. Sizes come from ``config/drl_nav.yaml`` (``network``). The convolutions use zero
padding (the scan is a 180-degree arc, not a ring as GIANT's). ``network.export_onnx``
writes the actor as ``drl_nav.onnx``; the run time (``baselines.drl_nav``) needs no torch.
"""

from __future__ import annotations

import torch
from giant_local_nav.observation import GOAL_FEATURES, VELOCITY_FEATURES
from torch import nn

from giant_experiments.baselines.drl_nav import VARIANT, DrlNavLayout, DrlNavNetworkParams
from giant_experiments.network import ActorCriticPair, GaussianActor, ValueCritic


class DrlNavBackbone(nn.Module):
    """The paper's feature extractor up to the 128-unit layer (the heads' input)."""

    def __init__(self, layout: DrlNavLayout, net: DrlNavNetworkParams) -> None:
        super().__init__()
        p = net.conv_padding
        self.conv = nn.Sequential(
            nn.Conv1d(layout.frames, net.conv1_channels, net.conv1_kernel, net.conv1_stride,
                      padding=p),
            nn.ReLU(),
            nn.Conv1d(net.conv1_channels, net.conv2_channels, net.conv2_kernel,
                      net.conv2_stride, padding=p),
            nn.ReLU(),
            nn.Flatten(),
        )
        length = net.conv_length(layout.beams)
        if length < 1:
            raise ValueError(f"{layout.beams} beams are too few for the DRL-Nav convolutions")
        self.scan_fc = nn.Sequential(nn.Linear(net.conv2_channels * length, net.scan_features),
                                     nn.ReLU())
        self.fc = nn.Sequential(
            nn.Linear(net.scan_features + GOAL_FEATURES + VELOCITY_FEATURES, net.hidden),
            nn.ReLU())

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        z = self.scan_fc(self.conv(obs["scans"]))
        return self.fc(torch.cat([z, obs["goal"], obs["velocity"]], dim=-1))


class DrlNavActor(GaussianActor):
    """The DRL-Nav policy: v = sigmoid, w = tanh means and a learned log std."""

    def __init__(self, layout: DrlNavLayout, net: DrlNavNetworkParams) -> None:
        super().__init__(DrlNavBackbone(layout, net), net.hidden, net.log_std_init)
        self.variant, self.obs_cfg, self.net_cfg = VARIANT, layout, net


class DrlNavCritic(ValueCritic):
    """V(o) with the actor's structure and separate weights."""

    def __init__(self, layout: DrlNavLayout, net: DrlNavNetworkParams) -> None:
        super().__init__(DrlNavBackbone(layout, net), net.hidden)


class DrlNavActorCritic(ActorCriticPair):
    """The PPO pair ``giant_train --variant drl_nav`` trains."""

    def __init__(self, layout: DrlNavLayout, net: DrlNavNetworkParams) -> None:
        super().__init__(DrlNavActor(layout, net), DrlNavCritic(layout, net))
