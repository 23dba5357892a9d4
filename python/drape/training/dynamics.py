"""Training the latent dynamics model on captures (supplement, "Dynamics training strategy"):
MSE in the latent space over multi-step rollouts, with a curriculum that lengthens
the rollout from 4 to 50 steps while the teacher-forcing probability falls from 0.9 to 0.02;
Adam. Each capture's first part trains, the rest is held out (Drape's default motions end
with a move unlike the training part's, then a held pose).

The latents' leading PCA components are smooth and large; the trailing ones are small and
close to white noise (latents.py keeps them at their own scale, so they weigh little in the
loss). A free rollout of a batch may
still leave float range early in training; such batches are skipped and counted rather than
learned from. docs/dynamics-evaluation.md measures the trained example against the ablations and
constant baselines.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from .. import _core, latents
from ..dataset import load_capture
from ..example_model import pooled_std
from ..models.dynamics import LatentDynamics
from ..motion import joint_groups, pose_features


@dataclass
class Sequence:
    name: str
    features: np.ndarray  # (T, 96) raw pose features
    latents: np.ndarray   # (T, d_z) extracted latents z* (latents.py)
    split: int            # frames [0, split) train, [split, T) are held out


@dataclass
class TrainingData:
    sequences: list
    space: _core.LatentSpace
    rig: _core.Rig | None
    groups: dict
    sources: list


@dataclass(frozen=True)
class Curriculum:
    iterations: int = 600
    batch: int = 32
    lr: float = 5e-5  # the paper's; 1e-4 already lets short runs on small captures diverge
    horizon: tuple = (4, 50)
    teacher_forcing: tuple = (0.9, 0.02)
    seed: int = 0

    def at(self, iteration: int) -> tuple[int, float]:
        """(rollout horizon, teacher-forcing probability) at an iteration: linear in progress."""
        p = iteration / max(1, self.iterations - 1)
        h = int(round(self.horizon[0] + (self.horizon[1] - self.horizon[0]) * p))
        return h, self.teacher_forcing[0] + (self.teacher_forcing[1] - self.teacher_forcing[0]) * p


def load_training_data(paths, train_fraction: float = 0.7, latent_dim: int = 128, extractor: str = "masked_crop",
                       settings: dict | None = None, space: _core.LatentSpace | None = None) -> TrainingData:
    """Latents and pose features of every capture; the latent space is fitted on the training
    parts only, unless one is given (a trained model's, to evaluate it)."""
    if space is not None:
        extractor, settings = space.extractor, dict(space.settings)
    if not 0 < train_fraction < 1:
        raise _core.DrapeError("the training fraction must lie strictly between 0 and 1")
    captures = [load_capture(p) for p in paths]
    if not captures:
        raise _core.DrapeError("training needs at least one capture")
    names = captures[0].joint_names
    for c in captures[1:]:
        if c.joint_names != names:
            raise _core.DrapeError(f"{c.path}: another skeleton than {captures[0].path}; train one character at a time")
    groups = joint_groups(names)
    feats, splits = [], []
    for c in captures:
        feats.append(latents.features(c, extractor_name=extractor, settings=settings))
        splits.append(max(2, int(round(train_fraction * c.frames))))
    if space is None:
        space = latents.fit(np.concatenate([f[:s] for f, s in zip(feats, splits)]), latent_dim, extractor, settings)
    sequences = [Sequence(str(c.path), pose_features(c.motion, groups, fps=c.fps), latents.encode(space, f), s)
                 for c, f, s in zip(captures, feats, splits)]
    rig = _character_rig(captures[0])
    return TrainingData(sequences, space, rig, {n: [names[j] for j in groups.joints_in(g)] for g, n in
                                                enumerate(_core.GROUP_NAMES)}, [str(p) for p in paths])


def _character_rig(capture):
    from ..avatar import load
    from ..motion import read_rig
    path = capture.meta.get("character", "")
    try:
        return load(path).rig if capture.meta.get("character_kind") == "avatar" else read_rig(path)
    except _core.DrapeError:
        return None


# The networks see the state clamped to this many latent units: a little beyond what training
# latents reach (the first components of Drape's captures to about 11, latents.py).
STATE_CLIP = 12.0


def fit_statistics(model, data: TrainingData):
    """Feature standardization and z_ref from the training parts (any LatentRollout)."""
    train = np.concatenate([s.features[: s.split] for s in data.sequences])
    with torch.no_grad():
        model.feature_mean.copy_(torch.from_numpy(train.mean(axis=0)))
        # One scale per kind of feature, shared by the groups: a feature that hardly varies in
        # the captures would otherwise turn real mocap's ordinary values into extreme inputs.
        model.feature_std.copy_(torch.from_numpy(pooled_std(train)))
        model.z_ref.copy_(torch.from_numpy(data.sequences[0].latents[0]))  # the first training frame's latent
    return model


def init_model(data: TrainingData, integrator: str = "implicit_spring_damper", seed: int = 0,
               state_clip: float = STATE_CLIP) -> LatentDynamics:
    """The spring-damper model to train. By default with the implicit spring and damper and the
    clamped state (models/dynamics.py): with the paper's update some gains in [0, 4], and real
    mocap, drive trained models past float range (docs/dynamics-evaluation.md)."""
    torch.manual_seed(seed)  # the initial weights: the same for either update
    model = LatentDynamics(latent_dim=data.space.projection.shape[0], frame_rate=30.0, integrator=integrator,
                           state_clip=state_clip).init_at_rest()
    with torch.no_grad():  # a gentle pose force to start with, so early long rollouts stay bounded
        model.nets["pose_force"].out.weight.mul_(0.1)
        model.nets["pose_force"].out.bias.zero_()
        model.latent_bank = torch.from_numpy(np.concatenate([s.latents[: s.split] for s in data.sequences]))
    model.joint_groups = data.groups
    return fit_statistics(model, data)


def _windows(data, rng, batch, horizon):
    """Random training windows of horizon + 2 frames (one before the start gives v_0)."""
    usable = [s for s in data.sequences if s.split >= horizon + 2]
    if not usable:
        raise _core.DrapeError(f"no capture has {horizon + 2} training frames; capture longer motions")
    weights = np.array([s.split - horizon - 1 for s in usable], dtype=np.float64)
    picks = rng.choice(len(usable), size=batch, p=weights / weights.sum())
    f, z = [], []
    for k in picks:
        s = usable[k]
        start = rng.integers(0, s.split - horizon - 1)
        f.append(s.features[start:start + horizon + 2])
        z.append(s.latents[start:start + horizon + 2])
    return torch.from_numpy(np.stack(f)), torch.from_numpy(np.stack(z))


def rollout_loss(model, features, targets, teacher_forcing, generator):
    """MSE of a rollout from the true state at window frame 1 (velocity from frames 0, 1) over
    the following frames; before each step, with probability teacher_forcing per sequence, the
    state is reset to the truth."""
    f = model.standardize(features)
    z, v = targets[:, 1], targets[:, 1] - targets[:, 0]
    loss = 0.0
    steps = targets.shape[1] - 2
    for t in range(2, targets.shape[1]):
        if t > 2 and teacher_forcing > 0:
            force = (torch.rand(z.shape[0], 1, generator=generator) < teacher_forcing).to(z.dtype)
            z = force * targets[:, t - 1] + (1 - force) * z
            v = force * (targets[:, t - 1] - targets[:, t - 2]) + (1 - force) * v
        z, v = model.step(f[:, t], z, v)
        loss = loss + torch.mean((z - targets[:, t]) ** 2)
    return loss / steps


def train(data: TrainingData, curriculum: Curriculum = Curriculum(), progress=print, model=None):
    """Trains `model` (any recurrent LatentRollout; by default init_model(data)) with the
    curriculum; returns it (its weights rounded to bfloat16 values, which the core streams at
    half the bytes) and the loss history."""
    torch.manual_seed(curriculum.seed)
    rng = np.random.default_rng(curriculum.seed)
    generator = torch.Generator().manual_seed(curriculum.seed)
    model = init_model(data, seed=curriculum.seed) if model is None else model
    opt = torch.optim.Adam(model.parameters(), lr=curriculum.lr)
    history, skipped = [], 0
    started = time.perf_counter()
    for it in range(curriculum.iterations):
        horizon, tf = curriculum.at(it)
        features, targets = _windows(data, rng, curriculum.batch, horizon)
        loss = rollout_loss(model, features, targets, tf, generator)
        if not torch.isfinite(loss):
            # A rare window drives a free rollout past float range; learning from it would
            # poison the weights. Skipped, counted, and fatal only when common.
            skipped += 1
            if skipped > max(5, curriculum.iterations // 10):
                raise _core.DrapeError(f"training diverged: {skipped} of {it + 1} batches blew up; lower --lr")
            continue
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        history.append(float(loss.detach()))
        if it % 25 == 0 or it == curriculum.iterations - 1:
            progress(f"iteration {it + 1}/{curriculum.iterations}: horizon {horizon}, teacher forcing {tf:.2f}, "
                     f"loss {history[-1]:.4f} ({time.perf_counter() - started:.0f} s)")
    if skipped:
        progress(f"{skipped} batches skipped: their free rollouts left float range")
    model.round_weights_to_bfloat16()
    if isinstance(model, LatentDynamics):  # the trained ranges of the pose force and the latent
        model.fit_pose_force_range((s.features[: s.split], s.latents[: s.split]) for s in data.sequences)
        model.fit_latent_radius(s.latents[: s.split] for s in data.sequences)
    return model, history


def fit_window(model, data: TrainingData, iterations: int = 2000, batch: int = 256, lr: float = 5e-4, seed: int = 0,
               progress=print):
    """Trains the stateless pose-window regressor (models/ablations.Window) by plain per-frame
    MSE on the training parts: it has no rollout to unroll, so it gets Adam at a higher rate."""
    rng = np.random.default_rng(seed)
    windows = torch.cat([model.windows(torch.from_numpy(s.features[None]))[0, : s.split] for s in data.sequences])
    targets = torch.from_numpy(np.concatenate([s.latents[: s.split] for s in data.sequences]))
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    for it in range(iterations):
        pick = torch.from_numpy(rng.integers(0, len(targets), size=batch))
        loss = torch.mean((model.net(windows[pick]) - targets[pick]) ** 2)
        opt.zero_grad()
        loss.backward()
        opt.step()
        if it % 500 == 0 or it == iterations - 1:
            progress(f"window regressor {it + 1}/{iterations}: loss {float(loss.detach()):.4f}")
    return model
