"""Avatar files and the latent dynamics rollout, over the core."""
from __future__ import annotations

import functools
import json
import os
import re
from dataclasses import dataclass
from typing import Union

import numpy as np

from . import _core
from .motion import GroupSpec, joint_groups, pose_features

InitSpec = Union[str, np.ndarray]


@dataclass(frozen=True)
class Rollout:
    """Latent trajectory: z and v are (frames, d_z), or (batch, frames, d_z) for a batched call."""

    z: np.ndarray
    v: np.ndarray
    frame_rate: float


class Dynamics:
    """The latent dynamics model of an avatar file."""

    def __init__(self, core_model: _core.DynamicsModel, trained: bool):
        self._model = core_model
        self.trained = trained

    @property
    def latent_dim(self) -> int:
        return self._model.latent_dim

    @property
    def frame_rate(self) -> float:
        return self._model.frame_rate

    @property
    def bank_size(self) -> int:
        return self._model.bank_size

    @property
    def z_ref(self) -> np.ndarray:
        return self._model.z_ref

    @property
    def core(self) -> _core.DynamicsModel:
        return self._model

    def initial_state(self, init: InitSpec = "rest") -> np.ndarray:
        """(batch, d_z) initial latents from "rest" (z_ref), "bank:N" (row N of the latent bank),
        "seed:N" (a normal draw with the latent bank's spread in each dimension) or an array of
        shape (d_z,) or (batch, d_z)."""
        if isinstance(init, np.ndarray) or not isinstance(init, str):
            z0 = np.asarray(init, dtype=np.float32)
            if z0.ndim == 1:
                z0 = z0[None]
            if z0.ndim != 2 or z0.shape[1] != self.latent_dim:
                raise _core.DrapeError(f"initial state must have shape ({self.latent_dim},) or (batch, {self.latent_dim})")
            return np.ascontiguousarray(z0)
        match = re.fullmatch(r"(rest)|bank:(\d+)|seed:(\d+)", init.strip())
        if not match:
            raise _core.DrapeError(f"initial state '{init}' is not one of rest, bank:N, seed:N")
        if match.group(1):
            return self.z_ref[None].copy()
        if match.group(2) is not None:
            row = int(match.group(2))
            if row >= self.bank_size:
                raise _core.DrapeError(f"latent bank row {row} does not exist (the bank has {self.bank_size} rows)")
            return self._model.latent_bank[row][None].copy()
        rng = np.random.default_rng(int(match.group(3)))
        spread = self._model.latent_bank.std(axis=0) if self.bank_size > 1 else np.ones(self.latent_dim)
        return (rng.standard_normal((1, self.latent_dim)) * spread).astype(np.float32)

    def joint_groups_for(self, joint_names, groups: GroupSpec = None) -> _core.JointGroups:
        """How a skeleton's joints map to the 14 groups: `groups` when given, else the model's own
        groups when the skeleton is the one it was trained on, else the name presets."""
        if groups is None:
            own = self._model.joint_groups
            names = set(joint_names)
            if own and all(j in names for joints in own.values() for j in joints):
                groups = own
        return joint_groups(list(joint_names), groups)

    def features(self, motion: _core.Motion, groups: GroupSpec = None) -> np.ndarray:
        """Pose features of `motion` at this model's frame rate, its joints grouped as
        joint_groups_for says."""
        return pose_features(motion, self.joint_groups_for(motion.joint_names, groups), fps=self.frame_rate)

    def rollout(self, motion: _core.Motion | None = None, *, features: np.ndarray | None = None,
                groups: GroupSpec = None, init: InitSpec = "rest", velocity: np.ndarray | None = None,
                stiffness: float = 1.0, damping: float = 1.0, pose_response: float = 1.0, threads: int = 2) -> Rollout:
        """Rolls the latent forward over a motion (resampled to the model's rate) or over
        precomputed features of shape (frames, 96) or (batch, frames, 96) at the model's rate
        (features from pose_features carry their rate, and another rate is refused).

        velocity: the initial latent velocity, shaped like the initial state (default zero); with
        `init` a state taken from an earlier rollout, it resumes that rollout.
        stiffness, damping, pose_response are the gains alpha_spring, alpha_damp, alpha_pose (>= 0).
        Frame 0 holds the initial state; the result keeps a batch axis when the features or the
        initial states have one."""
        if (motion is None) == (features is None):
            raise _core.DrapeError("give either a motion or precomputed features")
        if features is None:
            features = self.features(motion, groups)
        rate = getattr(features, "frame_rate", None)  # plain arrays are taken to be at the model's rate
        if rate is not None and abs(rate - self.frame_rate) > 1e-4 * self.frame_rate:
            raise _core.DrapeError(f"the features were computed at {rate:g} fps and this model steps at "
                                   f"{self.frame_rate:g} fps: compute them with its features(), or pass the motion")
        features = np.asarray(features, dtype=np.float32)
        z0 = self.initial_state(init)
        v0 = None
        if velocity is not None:
            v0 = np.asarray(velocity, dtype=np.float32)
            if v0.size != z0.size:
                raise _core.DrapeError(f"the initial velocity must have the initial state's shape {z0.shape}")
            v0 = np.ascontiguousarray(v0.reshape(z0.shape))
        batched = features.ndim == 3 or z0.shape[0] > 1
        z, v = _core.rollout(self._model, features, z0, pose=pose_response, damping=damping, spring=stiffness,
                             threads=threads, v0=v0)
        if not batched:
            z, v = z[0], v[0]
        return Rollout(z=z, v=v, frame_rate=self.frame_rate)


class AvatarModel:
    """An avatar file: provenance, rig and template mesh, and latent dynamics."""

    def __init__(self, path: str, core_avatar: _core.Avatar):
        self.path = path
        self.provenance = core_avatar.provenance
        self.rig = core_avatar.rig
        self.latents = core_avatar.latents  # the latent space the captures were encoded in, or None
        core_dynamics = core_avatar.dynamics  # each read validates and packs a copy: read once
        self.dynamics = Dynamics(core_dynamics, self.trained) if core_dynamics is not None else None
        self.gaussian_model = core_avatar.gaussian_avatar
        self._gaussians = None

    @property
    def gaussians(self) -> _core.GaussianAvatar | None:
        """The Gaussian avatar anchored on the rig's template mesh (built on first use), or None
        for files without a decoder."""
        if self._gaussians is None and self.gaussian_model is not None:
            self._gaussians = _core.GaussianAvatar(self.gaussian_model, self.rig)
        return self._gaussians

    def require_gaussians(self) -> _core.GaussianAvatar:
        if self.gaussians is None:
            raise _core.DrapeError(f"{self.path}: the file holds no Gaussian avatar (no decoder); it can be baked, "
                                   "not rendered")
        return self.gaussians

    @property
    def trained(self) -> bool:
        return self.provenance.trained

    @functools.cached_property
    def decoder_latent_dim(self) -> int:
        """The size of the z the decoder reads."""
        return json.loads(self.require_gaussians().model.config_json)["latent_dim"]

    def require_dynamics(self) -> Dynamics:
        """The dynamics model, or a DrapeError when the file holds none."""
        if self.dynamics is None:
            raise _core.DrapeError(f"{self.path}: the file holds no dynamics model")
        return self.dynamics

    def describe(self) -> str:
        """A human-readable summary, as `drape info` prints it."""
        p = self.provenance
        lines = [f"avatar file      {self.path}",
                 f"format version   {_core.AVATAR_FORMAT_VERSION}",
                 f"status           {'trained on ' + p.trained_on if p.trained else 'UNTRAINED (random weights; motion is not learned)'}",
                 f"made by          {p.command or '?'}",
                 f"created          {p.created or '?'} with Drape {p.drape_version or '?'}"]
        if p.note:
            lines.append(f"note             {p.note}")
        if self.rig is None:
            lines.append("rig              none")
        else:
            meshes = ", ".join(f"{m.name} ({len(m.positions)} vertices)" for m in self.rig.meshes) or "no mesh"
            lines.append(f"rig              {len(self.rig.joint_names)} joints; {meshes}")
        lines += self._describe_gaussians()
        if self.latents is not None:
            projection = self.latents.projection
            lines.append(f"latents          {self.latents.extractor}: {projection.shape[0]} PCA components of "
                         f"{projection.shape[1]} features")
        d = self.dynamics
        if d is None:
            lines.append("dynamics         none")
        else:
            sizes = d.core.layer_sizes
            own = d.core.joint_groups
            skeleton = (f"{sum(map(len, own.values()))} joints of its skeleton in 14 groups" if own
                        else "none stored (name presets)")
            lines += [f"dynamics         d_z={d.latent_dim}, pose features=96, {d.frame_rate:g} fps, latent bank of {d.bank_size}",
                      f"update           {d.core.integrator}" + (f", networks see the state clamped to "
                                                                  f"±{d.core.state_clip:g}" if d.core.state_clip < float("inf") else ""),
                      "limits           " + ", ".join([
                          f"latent within {d.core.latent_radius:.3g} of z_ref" if d.core.latent_radius < float("inf")
                          else "latent unlimited",
                          "pose force limited past its trained range" if d.core.limits_pose_force
                          else "pose force unlimited"]),
                      f"weights          " + ("bfloat16 values" if d.core.bf16_weights else
                                               "float32, used to 16 significant bits (two bfloat16 parts)")
                      + f": {d.core.step_weight_bytes / 1e6:.1f} MB read per step",
                      f"joint groups     {skeleton}",
                      *(f"  {name:<14} {' -> '.join(map(str, s))}" for name, s in sizes.items())]
        return "\n".join(lines)


    def _describe_gaussians(self) -> list:
        import json

        g = self.gaussian_model
        if g is None:
            return ["gaussians        none (no decoder: the file bakes latents but cannot be rendered)"]
        c = json.loads(g.config_json)
        status = "trained" if g.trained else "UNTRAINED (initial weights: the avatar is the bare template)"
        ups = " -> ".join(map(str, c["upsample_channels"]))
        return [f"gaussians        {g.gaussians} on a {c['uv_size']}x{c['uv_size']} UV map of mesh "
                f"{g.template_mesh}, SH degree {c['sh_degree']}; {status}",
                f"encoder          {6 * c['joints']} -> {c['encoder_hidden']} -> {c['encoder_hidden']} -> {c['driving_dim']}",
                f"decoder          N_in={c['tokens']} (x{c['token_features']}), d={c['width']}, "
                f"N_latent={c['latent_tokens']}, L={c['blocks']}, {c['heads']} heads, MLP x{c['mlp_ratio']}, "
                f"output {c['output_size']}x{c['output_size']}, upsampling {ups}"]


def load(path: os.PathLike | str) -> AvatarModel:
    """Loads and validates an avatar file (raises DrapeError naming what is wrong)."""
    path = os.fspath(path)
    return AvatarModel(path, _core.read_avatar(path))
