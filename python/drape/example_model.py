"""The example avatar file that ships with Drape until a trained one replaces it."""
from __future__ import annotations

import os

import numpy as np
import torch

from . import procedural
from .models.dynamics import LatentDynamics, export
from .motion import pose_features

NOTE = ("untrained: random force networks started near a stable spring-damper; the latent motion "
        "is not learned from any capture")


def make_example_model(path: os.PathLike | str, seed: int = 0, command: str = "") -> LatentDynamics:
    """Writes the untrained example model at the paper's sizes; the pose-feature statistics come
    from Drape's own default motion."""
    torch.manual_seed(seed)
    model = LatentDynamics(frame_rate=30.0).init_at_rest()
    f = pose_features(procedural.walk_turn_stop(fps=30.0), "drape")
    with torch.no_grad():
        model.feature_mean.copy_(torch.from_numpy(f.mean(0)))
        # A floor keeps features that barely vary in the default motion from being blown up.
        model.feature_std.copy_(torch.from_numpy(np.maximum(f.std(0), 1e-2).astype(np.float32)))
    export(model, path, trained=False, command=command or f"python3 -m drape example-model --out {os.fspath(path)}",
           note=NOTE)
    return model
