"""PyTorch reference of the latent dynamics model, and its export to the avatar file.

Same maths and indexing as core/src/dynamics/rollout.cpp: frame 0 holds (z_0, v_0 = 0); step t
reads f_pose[t] and the state of frame t - 1.
"""
from __future__ import annotations

import datetime
import math
import os

import torch
import torch.nn.functional as F
from torch import nn

from .. import _core

FORCE_NETS = _core.FORCE_NET_NAMES  # pose_force, stiffness, damping, mass
INTEGRATORS = ("semi_implicit_euler", "implicit_spring_damper")  # see core/include/drape/dynamics/model.hpp
POSITIVE = {"stiffness", "damping", "mass"}


def limit_pose_force(g: torch.Tensor, range_: torch.Tensor) -> torch.Tensor:
    """The core's limit_pose_force (core/include/drape/dynamics/model.hpp): g where |g| is
    within the trained range a, beyond it a + a tanh((|g| - a) / a), so never past 2a."""
    m = g.abs()
    limited = range_ + range_ * torch.tanh((m - range_) / range_)
    return torch.where(m <= range_, g, torch.copysign(limited, g))


class ForceMLP(nn.Module):
    """`hidden_layers` fully connected layers with GELU, then a linear map to d_z (softplus
    when the output must be positive)."""

    def __init__(self, in_dim: int, out_dim: int, width: int = 256, hidden_layers: int = 4, positive: bool = False):
        super().__init__()
        dims = [in_dim] + [width] * hidden_layers
        self.hidden = nn.ModuleList([nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:])])
        self.out = nn.Linear(width, out_dim)
        self.positive = positive

    def linear_layers(self) -> list[nn.Linear]:
        """Every linear layer in order, as the avatar file numbers them."""
        return [*self.hidden, self.out]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for layer in self.hidden:
            x = F.gelu(layer(x))
        x = self.out(x)
        return F.softplus(x) if self.positive else x


class LatentRollout(nn.Module):
    """What every latent model here shares: pose-feature standardization, the clamped state
    the networks see, and the rollout loop over `step`. The spring-damper model below and the
    evaluation's ablations (models/ablations.py) differ only in `step`."""

    def __init__(self, latent_dim: int, pose_dim: int, frame_rate: float, feature_clip: float, state_clip: float):
        super().__init__()
        self.latent_dim, self.pose_dim, self.frame_rate = latent_dim, pose_dim, float(frame_rate)
        self.feature_clip, self.state_clip = float(feature_clip), float(state_clip)
        self.register_buffer("feature_mean", torch.zeros(pose_dim))
        self.register_buffer("feature_std", torch.ones(pose_dim))
        self.register_buffer("z_ref", torch.zeros(latent_dim))

    def net_input(self, f: torch.Tensor, z: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        """[f; z; v; |v|] with the state clamped to +-state_clip, as the core builds it."""
        z, v = z.clamp(-self.state_clip, self.state_clip), v.clamp(-self.state_clip, self.state_clip)
        return torch.cat([f, z, v, torch.linalg.vector_norm(v, dim=-1, keepdim=True)], dim=-1)

    def step(self, f: torch.Tensor, z: torch.Tensor, v: torch.Tensor, pose: float = 1.0, damping: float = 1.0,
             spring: float = 1.0) -> tuple[torch.Tensor, torch.Tensor]:
        raise NotImplementedError

    @torch.no_grad()
    def round_weights_to_bfloat16(self):
        """Rounds every linear layer's weights to the nearest bfloat16 value (kept as float32;
        biases unchanged). The core then streams 2 bytes per weight instead of 4 and uses each
        weight exactly: it rolls out this module's numbers up to float rounding (within 1e-5 over
        300 steps, tested) at about twice the speed (core/include/drape/dynamics/dense_kernel.hpp).
        Trained and shipped models are rounded; each weight changes by at most 0.2 %."""
        for layer in self.modules():
            if isinstance(layer, nn.Linear):
                layer.weight.copy_(layer.weight.to(torch.bfloat16).float())
        return self

    def standardize(self, features: torch.Tensor) -> torch.Tensor:
        z = (features - self.feature_mean) / self.feature_std
        return z.clamp(-self.feature_clip, self.feature_clip)

    def forward(self, features: torch.Tensor, z0: torch.Tensor, pose: float = 1.0, damping: float = 1.0,
                spring: float = 1.0, v0: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """features (K or 1, T, 96) raw, z0 (K, d_z) -> z, v of shape (K, T, d_z)."""
        f = self.standardize(features).expand(z0.shape[0], -1, -1)
        z, v = z0, torch.zeros_like(z0) if v0 is None else v0
        zs, vs = [z], [v]
        for t in range(1, f.shape[1]):
            z, v = self.step(f[:, t], z, v, pose, damping, spring)
            zs.append(z)
            vs.append(v)
        return torch.stack(zs, 1), torch.stack(vs, 1)


class LatentDynamics(LatentRollout):
    __jit_ignored_attributes__ = ["joint_groups"]  # metadata for the file, not for TorchScript

    def __init__(self, latent_dim: int = 128, pose_dim: int = 96, width: int = 256, hidden_layers: int = 4,
                 frame_rate: float = 30.0, feature_clip: float = 5.0, integrator: str = "semi_implicit_euler",
                 state_clip: float = math.inf, latent_radius: float = math.inf):
        super().__init__(latent_dim, pose_dim, frame_rate, feature_clip, state_clip)
        self.latent_radius = float(latent_radius)  # how far from z_ref the latent may go (the core's)
        if integrator not in INTEGRATORS:
            raise _core.DrapeError(f"integrator '{integrator}' is not one Drape knows ({', '.join(INTEGRATORS)})")
        self.integrator = integrator
        self.joint_groups = {}  # group -> joint names of the skeleton trained on, when known
        in_dim = pose_dim + 2 * latent_dim + 1
        self.nets = nn.ModuleDict({name: ForceMLP(in_dim, latent_dim, width, hidden_layers, name in POSITIVE)
                                   for name in FORCE_NETS})
        self.register_buffer("latent_bank", torch.zeros(0, latent_dim))
        self.register_buffer("pose_force_range", torch.zeros(0))  # empty: no limit (fit_pose_force_range)

    @torch.no_grad()
    def init_at_rest(self, stiffness: float = 0.05, damping: float = 0.3, mass: float = 1.0,
                     output_scale: float = 0.1) -> "LatentDynamics":
        """Starts kappa, c, m near a stable spring-damper (kappa/m and c/m well inside the region
        where the unit-step update is stable) with small input-dependent variation, so an untrained
        model rolls out smoothly instead of diverging. Used for the untrained example and to start
        training; the pose force keeps PyTorch's default initialisation."""
        inv_softplus = lambda y: y + math.log(-math.expm1(-y))
        targets = {"stiffness": stiffness, "damping": damping, "mass": mass}
        for name, value in targets.items():
            last = self.nets[name].out
            last.weight.mul_(output_scale)
            last.bias.fill_(inv_softplus(value))
        return self

    @torch.no_grad()
    def zero_pose_force_at(self, rest_features: torch.Tensor) -> "LatentDynamics":
        """Shifts the pose force's output bias so that g = 0 for a character standing still in the
        given pose (raw features, (96,)) at z_ref: a latent at rest then stays at rest."""
        f = self.standardize(rest_features.reshape(1, -1))
        x = self.net_input(f, self.z_ref[None], torch.zeros(1, self.latent_dim))
        self.nets["pose_force"].out.bias.sub_(self.nets["pose_force"](x)[0])
        return self

    def step(self, f: torch.Tensor, z: torch.Tensor, v: torch.Tensor, pose: float = 1.0, damping: float = 1.0,
             spring: float = 1.0) -> tuple[torch.Tensor, torch.Tensor]:
        """One update from standardized features f (K, 96) and the state (K, d_z) of the previous frame."""
        x = self.net_input(f, z, v)
        g = self.nets["pose_force"](x)
        if self.pose_force_range.numel():
            g = limit_pose_force(g, self.pose_force_range)
        kappa = self.nets["stiffness"](x)
        c = self.nets["damping"](x)
        m = self.nets["mass"](x)
        if self.integrator == "implicit_spring_damper":
            v = (m * v + pose * g - spring * kappa * (z - self.z_ref)) / (m + damping * c + spring * kappa)
        else:
            v = v + (pose * g - damping * c * v - spring * kappa * (z - self.z_ref)) / m
        new = z + v
        if math.isfinite(self.latent_radius):  # a step past the radius is shortened towards z_ref
            offset = new - self.z_ref
            reach = torch.linalg.vector_norm(offset, dim=-1, keepdim=True)
            past = reach > self.latent_radius
            shortened = self.z_ref + offset * (self.latent_radius / torch.where(past, reach, torch.ones_like(reach)))
            new, v = torch.where(past, shortened, new), torch.where(past, shortened - z, v)
        return new, v

    @torch.no_grad()
    def fit_pose_force_range(self, sequences) -> "LatentDynamics":
        """Sets the pose force's range (per dimension, the largest |g|) over the states of
        training: `sequences` of (raw features (N, 96), extracted latents (N, d_z)) pairs of
        consecutive frames, each step reading the frame before, its velocity the difference
        from the one before that (zero at the first)."""
        peak = torch.zeros(self.latent_dim)
        for features, latents in sequences:
            features, latents = torch.as_tensor(features), torch.as_tensor(latents)
            z = latents[:-1]
            v = z - torch.cat([latents[:1], latents[:-2]])
            g = self.nets["pose_force"](self.net_input(self.standardize(features[1:]), z, v))
            peak = torch.maximum(peak, g.abs().amax(dim=0))
        self.pose_force_range = peak.clamp_min(1e-6)
        return self

    @torch.no_grad()
    def fit_latent_radius(self, latents, reach: float = 1.25) -> "LatentDynamics":
        """Sets the latent radius to `reach` times the farthest any of `latents` (arrays of
        extracted training latents) lies from z_ref."""
        farthest = max(float(torch.linalg.vector_norm(torch.as_tensor(z) - self.z_ref, dim=-1).max()) for z in latents)
        self.latent_radius = reach * farthest
        return self

    # --- the avatar file ---------------------------------------------------------------------

    def core_tensors(self) -> dict:
        out = {"feature_mean": self.feature_mean, "feature_std": self.feature_std, "z_ref": self.z_ref}
        if self.latent_bank.shape[0] > 0:
            out["latent_bank"] = self.latent_bank
        if self.pose_force_range.numel():
            out["pose_force_range"] = self.pose_force_range
        for name, net in self.nets.items():
            for i, layer in enumerate(net.linear_layers()):
                out[f"{name}.{i}.weight"] = layer.weight
                out[f"{name}.{i}.bias"] = layer.bias
        return {k: v.detach().cpu().float().contiguous().numpy() for k, v in out.items()}

    def to_core(self) -> _core.DynamicsModel:
        core = _core.DynamicsModel.from_tensors(self.core_tensors(), self.frame_rate, self.feature_clip,
                                                self.integrator, self.state_clip, self.latent_radius)
        core.joint_groups = self.joint_groups
        return core

    @classmethod
    def from_core(cls, core: _core.DynamicsModel) -> "LatentDynamics":
        t = core.tensors()
        sizes = core.layer_sizes["pose_force"]
        if any(s != sizes for s in core.layer_sizes.values()):
            raise _core.DrapeError(f"the force networks have different layer sizes ({core.layer_sizes}); "
                                   "the PyTorch reference needs them equal")
        model = cls(core.latent_dim, core.pose_dim, width=sizes[1], hidden_layers=len(sizes) - 2,
                    frame_rate=core.frame_rate, feature_clip=core.feature_clip, integrator=core.integrator,
                    state_clip=core.state_clip, latent_radius=core.latent_radius)
        state = {k: torch.from_numpy(t[k]) for k in ("feature_mean", "feature_std", "z_ref")}
        state["latent_bank"] = torch.from_numpy(t["latent_bank"]) if "latent_bank" in t else torch.zeros(0, core.latent_dim)
        state["pose_force_range"] = torch.from_numpy(t["pose_force_range"]) if "pose_force_range" in t else torch.zeros(0)
        for name in FORCE_NETS:
            for i in range(len(sizes) - 1):
                key = f"nets.{name}.out" if i == len(sizes) - 2 else f"nets.{name}.hidden.{i}"
                state[f"{key}.weight"] = torch.from_numpy(t[f"{name}.{i}.weight"])
                state[f"{key}.bias"] = torch.from_numpy(t[f"{name}.{i}.bias"])
        model.latent_bank, model.pose_force_range = state["latent_bank"], state["pose_force_range"]
        model.load_state_dict(state)
        model.joint_groups = core.joint_groups
        return model


def export(model: LatentDynamics, path: os.PathLike | str, *, trained: bool, trained_on: str = "", command: str = "",
           note: str = "", rig: _core.Rig | None = None, latents: _core.LatentSpace | None = None,
           gaussian_avatar: _core.GaussianAvatarModel | None = None) -> None:
    """Writes the model to an avatar file (atomically) with its provenance and, when given, the
    avatar's rig and template mesh, the latent space its latents were extracted in, and the
    Gaussian avatar (models/gaussian_avatar.py's core_model)."""
    p = _core.Provenance()
    p.trained, p.trained_on, p.command, p.note = trained, trained_on, command, note
    p.created = datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0).isoformat()
    p.drape_version = _core.__version__
    avatar = _core.Avatar()
    avatar.provenance = p
    avatar.rig = rig
    avatar.latents = latents
    avatar.dynamics = model.to_core()
    avatar.gaussian_avatar = gaussian_avatar
    _core.write_avatar(os.fspath(path), avatar)


def load(path: os.PathLike | str) -> LatentDynamics:
    """The dynamics of an avatar file as a PyTorch module."""
    from ..avatar import load as load_avatar
    return LatentDynamics.from_core(load_avatar(path).require_dynamics().core)
