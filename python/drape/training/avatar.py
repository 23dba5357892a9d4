"""Training the Gaussian avatar from captures (paper §3.2, "Avatar model training objective"):
the canonical Gaussian maps, the encoder and the decoder jointly, conditioned on the captures'
extracted latents z*, each frame rendered into a training camera by the core's splat renderer
(forward and backward, models/splatting.py) and compared with the capture:

    L = λ1 L1(rgb) + λs (1 − SSIM(rgb)) + λm L1(alpha, mask) [+ λg garment]

The optional garment term (`Schedule.garment`, off by default) is the mean distance of the
skirt proxy's Gaussians from the simulated skirt at the same frame: the captures carry the
simulation, whose mesh is the proxy's own grid (studio/garment.py, avatar_template.py), so each
Gaussian's point on it is known. It gives the decoder the garment's large displacements, which
image gradients alone move a Gaussian toward only as far as its footprint reaches.

With `Schedule.rollout_share`, that share of the views is conditioned on the dynamics' rollout
over the capture's motion (from z_ref at rest, as an artist's rollout starts) instead of z*,
against the same targets: the decoder learns what to draw from the latents it will be given,
and, where they are wrong, to lean on the pose.

LPIPS needs pretrained VGG/AlexNet weights, which cannot be downloaded here; D-SSIM (as 3DGS
uses) stands in for the perceptual term. Held-out cameras (the capture's `held_out` flag) are
never rendered in training; each capture's first `train_fraction` of frames trains (the rest is
held out, as for the dynamics).
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F

from .. import _core
from ..atomic import replacing
from ..avatar_template import template_rig
from ..models.decoder import DecoderConfig
from ..models.gaussian_avatar import GaussianAvatar
from ..models.splatting import render
from ..motion import in_joint_order
from .dynamics import TrainingData

# Adam's step size per parameter group: the canonical maps are in metres, radians, log-scale and
# logit units, far apart from the networks'.
DEFAULT_RATES = {"offsets": 2e-4, "rotations": 1e-3, "log_scales": 5e-3, "opacity_logits": 3e-2, "colours": 1e-2,
                 "networks": 3e-4}


@dataclass(frozen=True)
class Schedule:
    iterations: int = 2000
    views_per_step: int = 2      # (frame, camera) pairs rendered per step
    rates: dict = field(default_factory=lambda: dict(DEFAULT_RATES))
    final_rate: float = 0.1      # learning rates decay exponentially to this fraction
    l1: float = 1.0
    ssim: float = 0.2
    mask: float = 0.5
    seed: int = 0
    pose_only: bool = False      # the paper's baseline: the same decoder without the latent (z = 0)
    garment: float = 0.0         # λg: weight of the garment term (metres), 0 for none
    rollout_share: float = 0.0   # share of views conditioned on the dynamics' rollout, not on z*


@dataclass
class AvatarData:
    """What training reads per capture: frames, training cameras, latents, pose input, joint poses."""
    captures: list
    latents: list          # per capture (T, d_z) extracted z* (latents.py)
    pose_inputs: list      # per capture (T, 6J)
    joint_rotations: list  # per capture (T, J, 4)
    joint_positions: list  # per capture (T, J, 3)
    splits: list           # frames [0, split) train
    rig: _core.Rig         # the template rig (body + garment proxy)
    rolled: list = field(default_factory=list)  # per capture (T, d_z): the dynamics' rollout from rest, if given
    garment: dict = field(default_factory=dict)  # per UV size, garment_correspondence's result
    _images: dict = field(default_factory=dict)

    def training_views(self):
        return [(c, f, cam) for c, cap in enumerate(self.captures) for f in range(self.splits[c])
                for cam in cap.training_cameras]

    def target(self, capture: int, frame: int, camera):
        key = (capture, frame, camera.name)
        if key not in self._images:
            cap = self.captures[capture]
            self._images[key] = (cap.image(camera, frame), cap.mask(camera, frame))
        rgb, mask = self._images[key]
        return torch.tensor(rgb, dtype=torch.float32) / 255.0, torch.tensor(mask, dtype=torch.float32)


def prepare(data: TrainingData, dynamics=None) -> AvatarData:
    """The avatar's view of the dynamics trainer's data (same captures, latents and splits), and
    with `dynamics` (a models LatentRollout) each capture's latents rolled out from z_ref over
    its motion, as an artist's rollout gives them to the decoder."""
    from ..dataset import load_capture

    if data.rig is None:
        raise _core.DrapeError("the captures do not say which character they show (meta.json 'character'); "
                               "an avatar needs its rig and template mesh")
    rig = template_rig(data.rig)
    captures = [load_capture(s.name) for s in data.sequences]
    out = AvatarData(captures, [s.latents for s in data.sequences], [], [], [], [s.split for s in data.sequences], rig)
    for cap in captures:
        if not cap.training_cameras:
            raise _core.DrapeError(f"{cap.path}: every camera is held out; nothing to train on")
        motion = in_joint_order(cap.motion, rig.joint_names)
        out.pose_inputs.append(_core.pose_input(rig, motion))
        rot, pos = _core.posed_joints(rig, motion)
        out.joint_rotations.append(rot.astype(np.float32))
        out.joint_positions.append(pos.astype(np.float32))
    if dynamics is not None:
        with torch.inference_mode():
            for s in data.sequences:
                z, _ = dynamics(torch.as_tensor(s.features)[None], dynamics.z_ref[None])
                out.rolled.append(z[0].numpy())
    return out


def garment_correspondence(texels: np.ndarray, size: int) -> tuple:
    """Which of the Gaussians at `texels` (of a size x size map) lie on the skirt proxy, and for
    each the simulated skirt's grid vertices (RINGS x SEGMENTS, ring-major) around its texel with
    their bilinear weights, (n, 4) each: the proxy's UVs are that grid, opened along a seam
    (avatar_template.py); texel k's centre is ((k % S + 0.5) / S, (k // S + 0.5) / S)."""
    from ..avatar_template import BODY_V, SKIRT_V
    from ..studio.garment import RINGS, SEGMENTS

    u, v = (texels % size + 0.5) / size, (texels // size + 0.5) / size
    skirt = np.nonzero(v > BODY_V)[0]
    s = np.clip((u[skirt] - 0.01) / 0.98, 0, 1) * SEGMENTS
    r = np.clip((v[skirt] - SKIRT_V[0]) / (SKIRT_V[1] - SKIRT_V[0]), 0, 1) * (RINGS - 1)
    r0, s0 = np.minimum(np.floor(r).astype(int), RINGS - 2), np.floor(s).astype(int)
    fr, fs = r - r0, s - s0
    corners = ((0, 0, (1 - fr) * (1 - fs)), (0, 1, (1 - fr) * fs), (1, 0, fr * (1 - fs)), (1, 1, fr * fs))
    vertices = np.stack([(r0 + dr) * SEGMENTS + (s0 + ds) % SEGMENTS for dr, ds, _ in corners], 1)
    weights = np.stack([w for _, _, w in corners], 1).astype(np.float32)
    return skirt, vertices, weights


def garment_loss(model: GaussianAvatar, means, data: AvatarData, capture: int, frame: int):
    """Mean distance (metres) of the skirt Gaussians' posed means (N, 3) from their points on the
    simulated skirt."""
    from ..studio.garment import RINGS, SEGMENTS

    size = model.config.uv_size
    if size not in data.garment:
        data.garment[size] = garment_correspondence(model.texels.numpy(), size)
    skirt, vertices, weights = data.garment[size]
    simulated = data.captures[capture].garment_vertices[frame]
    if len(simulated) != RINGS * SEGMENTS:
        raise _core.DrapeError(f"{data.captures[capture].path}: the garment has {len(simulated)} vertices, not the "
                               f"{RINGS * SEGMENTS} of Drape's skirt; the garment term needs captures of it")
    target = torch.from_numpy((weights[..., None] * simulated[vertices]).sum(1).astype(np.float32))
    return (means[skirt] - target).norm(dim=-1).mean()


def ssim_terms(a, b, window: int = 11, sigma: float = 1.5):
    """The (1, 3, H, W) SSIM map of (H, W, 3) images in [0, 1], Gaussian window (as 3DGS
    computes it)."""
    x, y = a.permute(2, 0, 1)[None], b.permute(2, 0, 1)[None]
    g = torch.exp(-((torch.arange(window) - window // 2) ** 2) / (2 * sigma * sigma))
    g = (g / g.sum()).to(a.dtype)
    kernel = (g[:, None] * g[None, :]).expand(3, 1, window, window)
    blur = lambda t: F.conv2d(t, kernel, padding=window // 2, groups=3)
    mx, my = blur(x), blur(y)
    vx, vy, cxy = blur(x * x) - mx * mx, blur(y * y) - my * my, blur(x * y) - mx * my
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    return ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2))


def ssim(a, b):
    return ssim_terms(a, b).mean()


def psnr(a, b, mask=None) -> float:
    err = (a - b) ** 2
    mse = float(err.mean() if mask is None else err[mask.bool()].mean())
    return float("inf") if mse == 0 else 10 * math.log10(1.0 / mse)


def init_avatar(config: DecoderConfig, rig: _core.Rig, seed: int = 0) -> GaussianAvatar:
    torch.manual_seed(seed)
    anchors = _core.uv_anchors(rig.meshes[0], config.uv_size)
    return GaussianAvatar(config, anchors, np.asarray(rig.rest_positions))


def _optimizer(model: GaussianAvatar, rates: dict):
    maps = [n for n in DEFAULT_RATES if n != "networks"]
    groups = [{"params": [getattr(model, n)], "lr": rates[n], "name": n} for n in maps]
    groups.append({"params": [*model.encoder.parameters(), *model.decoder.parameters()], "lr": rates["networks"],
                   "name": "networks"})
    return torch.optim.Adam(groups)


class Diverged(Exception):
    """The Gaussians left float range (train() reports it with the iteration)."""


def view_loss(model, data: AvatarData, capture: int, frame: int, camera, schedule: Schedule, rolled: bool = False):
    """The loss of one frame seen by one camera, and the rendered image with its target;
    `rolled`: conditioned on the dynamics' rollout (AvatarData.rolled) instead of z*."""
    z = torch.from_numpy((data.rolled if rolled else data.latents)[capture][frame][None])
    if schedule.pose_only:
        z = torch.zeros_like(z)
    g = model(torch.from_numpy(data.pose_inputs[capture][frame][None]), z,
              torch.from_numpy(data.joint_rotations[capture][frame][None]),
              torch.from_numpy(data.joint_positions[capture][frame][None]))
    if not all(bool(torch.isfinite(t).all()) for t in g):
        raise Diverged()
    rgb, alpha, _ = render(*(t[0] for t in g), camera)
    target, mask = data.target(capture, frame, camera)
    loss = (schedule.l1 * (rgb - target).abs().mean() + schedule.ssim * (1 - ssim(rgb, target)) +
            schedule.mask * (alpha - mask).abs().mean())
    if schedule.garment > 0:
        loss = loss + schedule.garment * garment_loss(model, g[0][0], data, capture, frame)
    return loss, rgb.detach(), target


def save_checkpoint(path, model, opt, iteration, config, schedule):
    with replacing(path) as partial:
        torch.save({"model": model.state_dict(), "optimizer": opt.state_dict(), "iteration": iteration,
                    "config": config.to_dict(), "pose_only": schedule.pose_only, "garment": schedule.garment,
                    "rollout_share": schedule.rollout_share}, partial)


def train(data: AvatarData, config: DecoderConfig, schedule: Schedule = Schedule(), progress=print,
          checkpoint: str | None = None, resume: bool = False, checkpoint_every: int = 100) -> tuple:
    """Trains a GaussianAvatar; returns it and the loss history. With `checkpoint`, the state is
    saved every `checkpoint_every` iterations (atomically) and `resume` continues from it."""
    if schedule.rollout_share > 0 and not data.rolled:
        raise _core.DrapeError("a rollout share needs the dynamics' rollouts: prepare(data, dynamics)")
    model = init_avatar(config, data.rig, schedule.seed)
    opt = _optimizer(model, schedule.rates)
    start = 0
    if resume and checkpoint and os.path.exists(checkpoint):
        state = torch.load(checkpoint, weights_only=True)
        if state["config"] != config.to_dict() or state["pose_only"] != schedule.pose_only:
            raise _core.DrapeError(f"{checkpoint}: a checkpoint of another decoder config; remove it or change --config")
        if (state.get("garment", 0.0), state.get("rollout_share", 0.0)) != (schedule.garment, schedule.rollout_share):
            raise _core.DrapeError(f"{checkpoint}: a checkpoint of another --garment-weight or --rollout-share; "
                                   "remove it or give the same")
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        start = state["iteration"]
        progress(f"resuming from {checkpoint} at iteration {start}")
    decay = schedule.final_rate ** (1.0 / max(1, schedule.iterations))
    views = data.training_views()
    rng = np.random.default_rng(schedule.seed + start)
    history, best = [], math.inf
    began = time.perf_counter()
    for it in range(start, schedule.iterations):
        for group in opt.param_groups:
            group["lr"] = schedule.rates[group["name"]] * decay ** it
        opt.zero_grad()
        total, scores = 0.0, []
        for k in rng.choice(len(views), size=schedule.views_per_step, replace=len(views) < schedule.views_per_step):
            c, f, cam = views[k]
            rolled = schedule.rollout_share > 0 and bool(rng.random() < schedule.rollout_share)
            try:
                loss, rgb, target = view_loss(model, data, c, f, cam, schedule, rolled)
            except Diverged:
                total = float("nan")
                break
            (loss / schedule.views_per_step).backward()
            total += float(loss.detach()) / schedule.views_per_step
            scores.append(psnr(rgb, target))
        if not math.isfinite(total) or (it - start > 50 and total > 10 * best):
            raise _core.DrapeError(f"avatar training diverged at iteration {it + 1}: loss {total:.4g} (best so far "
                                   f"{best:.4g}); try lower learning rates (--lr)")
        torch.nn.utils.clip_grad_norm_([p for g in opt.param_groups for p in g["params"]], 10.0)
        opt.step()
        best = min(best, total)
        history.append(total)
        done = it + 1
        if done % 25 == 0 or done == schedule.iterations:
            rate = (done - start) / max(1e-9, time.perf_counter() - began)
            eta = (schedule.iterations - done) / max(rate, 1e-9)
            progress(f"iteration {done}/{schedule.iterations}: loss {np.mean(history[-25:]):.4f}, "
                     f"PSNR {np.mean(scores):.1f} dB, {rate:.1f} it/s, ETA {eta // 60:.0f} min {eta % 60:02.0f} s")
        if checkpoint and (done % checkpoint_every == 0 or done == schedule.iterations):
            save_checkpoint(checkpoint, model, opt, done, config, schedule)
    return model, history


def decoder_config(spec: str, joints: int, latent_dim: int) -> DecoderConfig:
    """A preset name (paper, small, tiny) or a JSON file of DecoderConfig fields; the joints and
    the latent size always come from the rig and the latent space."""
    import dataclasses
    import json

    from ..models.decoder import preset

    if os.path.exists(spec):
        try:
            fields = json.loads(open(spec).read())
        except (OSError, ValueError) as e:
            raise _core.DrapeError(f"{spec}: cannot read the decoder config ({e})") from None
        if not isinstance(fields, dict):
            raise _core.DrapeError(f"{spec}: a decoder config is a JSON object")
        base = DecoderConfig.from_dict({"joints": joints, **fields, "latent_dim": latent_dim})
    else:
        base = preset(spec, joints)
    return dataclasses.replace(base, joints=joints, latent_dim=latent_dim)


def train_avatar_file(captures, out: str, *, config: str = "small", schedule: Schedule = Schedule(),
                      dynamics: str | None = None, dynamics_iterations: int = 300, train_fraction: float = 0.7,
                      checkpoint: str | None = None, resume: bool = False, extractor: str | None = None,
                      command: str = "", progress=print) -> dict:
    """`drape train-avatar`: latents of the captures (in the latent space of `dynamics`, a trained
    avatar file, when given; else fitted here to the `extractor`'s features, masked_crop unless
    named, and the dynamics trained too), the avatar trained, all written to one avatar file.
    Returns figures for the report."""
    from ..avatar import load as load_avatar
    from ..models import dynamics as dynamics_model
    from ..models.gaussian_avatar import core_model
    from . import dynamics as training

    if schedule.rollout_share > 0 and schedule.pose_only:
        raise _core.DrapeError("a pose-only decoder reads no latent: --rollout-share needs one")
    space, dynamics_note = None, ""
    if dynamics is not None:
        source = load_avatar(dynamics)
        if source.latents is None or not source.trained:
            raise _core.DrapeError(f"{dynamics}: not a trained avatar file with a latent space (train-dynamics makes one)")
        space = source.latents
        if extractor not in (None, space.extractor):
            raise _core.DrapeError(f"{dynamics} holds {space.extractor} latents, not {extractor}: the avatar "
                                   "keeps the latent space of its dynamics")
        dynamics_note = f"; its latent space and dynamics from {dynamics}, trained on {source.provenance.trained_on}"
    data = training.load_training_data(captures, train_fraction, extractor=extractor or "masked_crop", space=space)
    if dynamics is not None:
        dyn = dynamics_model.load(dynamics)
    else:
        progress("training the latent dynamics first")
        dyn, _ = training.train(data, training.Curriculum(iterations=dynamics_iterations), progress=progress)
    avatar_data = prepare(data, dyn if schedule.rollout_share > 0 else None)
    cfg = decoder_config(config, len(avatar_data.rig.joint_names), data.space.projection.shape[0])
    progress(f"{len(avatar_data.training_views())} training views; {cfg.uv_size}x{cfg.uv_size} UV map")
    model, history = train(avatar_data, cfg, schedule, progress=progress, checkpoint=checkpoint or f"{out}.ckpt",
                           resume=resume)
    what = "pose-only baseline (no latent)" if schedule.pose_only else "decoder conditioned on the latents"
    if schedule.garment > 0:
        what += f", garment term {schedule.garment:g}"
    if schedule.rollout_share > 0:
        what += f", {schedule.rollout_share:.0%} of views on the dynamics' rollout"
    final = float(np.mean(history[-50:])) if history else float("nan")
    dynamics_model.export(
        dyn, out, trained=True, trained_on=", ".join(data.sources), command=command,
        note=f"Gaussian avatar ({what}) trained {schedule.iterations} iterations, final loss {final:.4f}"
             f"{dynamics_note}",
        rig=avatar_data.rig, latents=data.space, gaussian_avatar=core_model(model, trained=True))
    return {"final_loss": final, "gaussians": len(model.texels)}
