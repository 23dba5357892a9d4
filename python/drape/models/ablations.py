"""The alternatives the evaluation sets beside the spring-damper model (issue 4; paper §4.3's
design ablation and the prior work it argues against). Each has one MLP of the force networks'
size (4 layers of 256, GELU) on the same inputs, and trains on the same data:

(c) `window`: z_t regressed from the last `window` frames of pose features, with no state.
(d) `direct`: z_t = h([f_t; z_{t-1}; v_{t-1}; |v_{t-1}|]).
(e) `velocity`: z_t = z_{t-1} + h(...).
(f) `acceleration`: v_t = v_{t-1} + h(...), z_t = z_{t-1} + v_t, with no spring or damper.

The gains have nothing to act on here and are ignored.
"""
from __future__ import annotations

import torch

from .dynamics import ForceMLP, LatentRollout

RECURRENT = ("direct", "velocity", "acceleration")
KINDS = ("window",) + RECURRENT
LABELS = {"window": "(c) pose-window regressor", "direct": "(d) direct z_t", "velocity": "(e) velocity",
          "acceleration": "(f) acceleration, no spring-damper"}


class Recurrent(LatentRollout):
    def __init__(self, kind: str, latent_dim: int, pose_dim: int = 96, width: int = 256, hidden_layers: int = 4,
                 frame_rate: float = 30.0, feature_clip: float = 5.0, state_clip: float = float("inf")):
        super().__init__(latent_dim, pose_dim, frame_rate, feature_clip, state_clip)
        assert kind in RECURRENT
        self.kind = kind
        self.net = ForceMLP(pose_dim + 2 * latent_dim + 1, latent_dim, width, hidden_layers)
        with torch.no_grad():  # small outputs to start with: z near its mean (direct), or near z_{t-1}
            self.net.out.weight.mul_(0.1)
            self.net.out.bias.zero_()

    def step(self, f, z, v, pose: float = 1.0, damping: float = 1.0, spring: float = 1.0):
        h = self.net(self.net_input(f, z, v))
        if self.kind == "direct":
            z_next = h
        elif self.kind == "velocity":
            z_next = z + h
        else:
            z_next = z + v + h
        return z_next, z_next - z


class Window(LatentRollout):
    def __init__(self, latent_dim: int, window: int = 10, pose_dim: int = 96, width: int = 256,
                 hidden_layers: int = 4, frame_rate: float = 30.0, feature_clip: float = 5.0):
        super().__init__(latent_dim, pose_dim, frame_rate, feature_clip, float("inf"))
        self.window = window
        self.net = ForceMLP(pose_dim * window, latent_dim, width, hidden_layers)

    def windows(self, features: torch.Tensor) -> torch.Tensor:
        """(K, T, 96) raw -> (K, T, window * 96) standardized, the first frame repeated before the start."""
        f = self.standardize(features)
        padded = torch.cat([f[:, :1].expand(-1, self.window - 1, -1), f], dim=1)
        return padded.unfold(1, self.window, 1).transpose(2, 3).reshape(f.shape[0], f.shape[1], -1)

    def forward(self, features, z0, pose: float = 1.0, damping: float = 1.0, spring: float = 1.0, v0=None):
        z = self.net(self.windows(features)).expand(z0.shape[0], -1, -1)
        return z, torch.diff(z, dim=1, prepend=z[:, :1])
