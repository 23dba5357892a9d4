"""Evaluating a trained latent dynamics model (issue: capture studio and trained dynamics).

Side by side on the same captures: (a) the model, (a') the same model trained with the paper's
update, (b) the static z_ref, (c)-(f) the ablations of models/ablations.py trained on the same
training parts, and the last training latent held. Figures: held-out latent MSE, jitter and
settling; stability over the gains on long looped rollouts; cross-driving with CMU mocap; what
each gain does; a picture of the nearest training frames. The spring-damper models roll out
in the core, the ablations in PyTorch. `report()` renders the markdown of
docs/dynamics-evaluation.md.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import torch

from .. import _core
from ..avatar import Dynamics, load
from ..models import ablations
from ..motion import pose_features, read_bvh
from ..training import dynamics as training

FULL, PAPER = "(a) full model", "(a') full model, the paper's update"
STATIC, HELD = "(b) static z_ref", "last training latent held"
FIRST = "first latent held"
MEAN = "mean training latent"  # the least-MSE constant over the training frames: where a model that cannot tell ends up
MOVING = 1.0  # rad/s: a body whose every group turns slower than this (over HOLD_WINDOW) holds its pose
HOLD_WINDOW = 9  # frames: real capture's noise alone turns a standing body's joints at about 0.5 rad/s
BAND = 0.1    # settled: within this fraction of the truth's largest excursion after the stop


@dataclass
class Method:
    """Something that rolls latents out: the core's model or a PyTorch one."""
    label: str
    dynamics: object  # avatar.Dynamics, or a models LatentRollout
    has_gains: bool

    def rollout(self, features, z0, v0=None, stiffness=1.0, damping=1.0, pose=1.0, history=None):
        """(z, v) as numpy arrays, or None when the rollout left float range. `history`: the
        pose features before the first frame, for the pose-window regressor's first windows."""
        if isinstance(self.dynamics, Dynamics):
            try:
                r = self.dynamics.rollout(features=features, init=z0, velocity=v0, stiffness=stiffness,
                                          damping=damping, pose_response=pose)
            except _core.NonFiniteError:
                return None
            return r.z, r.v
        lead = 0
        if isinstance(self.dynamics, ablations.Window) and history is not None and len(history):
            lead = min(len(history), self.dynamics.window - 1)
            features = np.concatenate([history[-lead:], features])
        with torch.inference_mode():
            z0 = torch.as_tensor(np.asarray(z0, np.float32)).reshape(1, -1)
            v0 = None if v0 is None else torch.as_tensor(np.asarray(v0, np.float32)).reshape(1, -1)
            z, v = self.dynamics(torch.as_tensor(features)[None], z0, v0=v0)
        z, v = z[0, lead:].numpy(), v[0, lead:].numpy()
        return (z, v) if np.isfinite(z).all() else None


def load_training_data(model_path, captures, train_fraction=0.7):
    """The captures' pose features and latents, in the model's own latent space."""
    space = _core.read_avatar(str(model_path)).latents
    if space is None:
        raise _core.DrapeError(f"{model_path}: holds no latent space (was it trained by train-dynamics?)")
    return training.load_training_data(captures, train_fraction, space=space)


def train_ablations(data, iterations: int, state_clip: float = training.STATE_CLIP, progress=print) -> list[Method]:
    """(a') and (c)-(f), trained on the same training parts with the same curriculum and the
    evaluated model's state clamp."""
    curriculum = training.Curriculum(iterations=iterations)
    d = data.space.projection.shape[0]
    progress(f"training {PAPER}")
    paper, _ = training.train(data, curriculum, progress=lambda _: None,
                              model=training.init_model(data, "semi_implicit_euler", curriculum.seed, state_clip))
    methods = [Method(PAPER, for_trained(paper), True)]
    progress(f"training {ablations.LABELS['window']}")
    torch.manual_seed(curriculum.seed)
    window = training.fit_window(training.fit_statistics(ablations.Window(d), data), data, progress=lambda _: None)
    methods.append(Method(ablations.LABELS["window"], window.eval(), False))
    for kind in ablations.RECURRENT:
        progress(f"training {ablations.LABELS[kind]}")
        torch.manual_seed(curriculum.seed)
        model = training.fit_statistics(ablations.Recurrent(kind, d, state_clip=state_clip), data)
        model, _ = training.train(data, curriculum, progress=lambda _: None, model=model)
        methods.append(Method(ablations.LABELS[kind], model.eval(), False))
    return methods


def evaluate(model_path, captures, clips=(), frames: int = 20000, train_fraction: float = 0.7,
             ablation_iterations: int = 300, mocap_captures=(), progress=print) -> tuple[dict, list, object, object]:
    """(every figure of the report, the methods, the training data, the mocap captures' data or
    None), the captures read once;
    `ablation_iterations` 0 leaves the ablations out; `mocap_captures` are captures of the
    character performing held-out mocap (cross-driving with the garment's truth)."""
    model = load(model_path)
    dyn = model.require_dynamics()
    data = load_training_data(model_path, captures, train_fraction)
    mocap_data = (training.load_training_data(mocap_captures, train_fraction, space=data.space)
                  if mocap_captures else None)
    methods = [Method(FULL, dyn, True)]
    if ablation_iterations > 0:
        methods += train_ablations(data, ablation_iterations, dyn.core.state_clip, progress)
    p = model.provenance
    progress("evaluating")
    return {"model": str(model_path), "provenance": ("trained on " + p.trained_on) if p.trained else "UNTRAINED",
            "ablation_iterations": ablation_iterations, "methods": [m.label for m in methods],
            "held_out": held_out(methods, data), "stability": stability(methods, data, frames=frames),
            "cross_driving": cross_driving(methods, clips), "gains": gains(dyn, data),
            **({} if mocap_data is None else mocap_results(methods, data, mocap_data))}, methods, data, mocap_data


def mocap_results(methods, data, mocap_data) -> dict:
    rows = mocap(methods, mocap_data)
    norm = training_norm(data)
    return {"mocap": rows, "training_max_norm_z": norm, "mocap_goals": mocap_goals(rows, norm)}


def _jitter(z: np.ndarray) -> float:
    """Mean norm of the second difference of a latent trajectory."""
    return float(np.linalg.norm(np.diff(z, 2, axis=0), axis=1).mean()) if len(z) > 2 else 0.0


def stop_frame(features: np.ndarray) -> int | None:
    """The first frame from which the body holds its pose to the end (every group's mean
    angular speed, averaged over HOLD_WINDOW frames, below MOVING), or None when it is still
    moving at the end."""
    omega = features[:, 1:84:6]
    k = HOLD_WINDOW // 2
    padded = np.pad(omega, ((k, k), (0, 0)), mode="edge")
    smooth = np.stack([np.convolve(padded[:, g], np.ones(HOLD_WINDOW) / HOLD_WINDOW, mode="valid")
                       for g in range(omega.shape[1])], axis=1)
    moving = np.nonzero(smooth.max(axis=1) > MOVING)[0]
    stop = 0 if len(moving) == 0 else int(moving[-1]) + 1
    return stop if stop < len(features) else None


def _distance(z, z_ref):
    """|z - z_ref| over a 5-frame running mean: the extracted latents are noisy frame to frame."""
    d = np.linalg.norm(z - z_ref, axis=1)
    return np.convolve(np.pad(d, 2, mode="edge"), np.ones(5) / 5, mode="valid")


def settling_frames(z, z_ref, stop: int, band: float) -> int:
    """Frames after `stop` until |z - z_ref| stays within `band` of where it ends."""
    d = _distance(z, z_ref)[stop:]
    outside = np.nonzero(np.abs(d - d[-5:].mean()) > band)[0]
    return 0 if len(outside) == 0 else int(outside[-1]) + 1


def _compare(methods, name, features, truth, z0, v0, history, held_label, held) -> dict:
    """Every method's free rollout over `features` from (z0, v0), beside z_ref and a held
    latent, against the extracted latents `truth`: MSE, jitter, max |z| and settling."""
    z_ref = methods[0].dynamics.z_ref
    rolled = {m.label: m.rollout(features, z0, v0, history=history) for m in methods}
    rolled = {k: (np.full(truth.shape, np.inf, np.float32) if r is None else r[0]) for k, r in rolled.items()}
    rolled[STATIC] = np.broadcast_to(z_ref, truth.shape)
    bank = np.asarray(methods[0].dynamics.core.latent_bank)
    if len(bank):  # a file may hold no bank (the format allows it): then no such baseline
        rolled[MEAN] = np.broadcast_to(bank.mean(axis=0), truth.shape)
    rolled[held_label] = np.broadcast_to(held, truth.shape)
    row = {"capture": name, "frames": len(truth),
           "mse": {k: float(((z - truth) ** 2).mean()) for k, z in rolled.items()},
           "jitter": {**{k: _jitter(z) for k, z in rolled.items()}, "extracted": _jitter(truth)},
           "max_norm_z": {**{m.label: float(np.linalg.norm(rolled[m.label], axis=1).max()) for m in methods},
                          "extracted": float(np.linalg.norm(truth, axis=1).max())}}
    stop = stop_frame(features)
    if stop is not None and len(truth) - stop >= 20:
        d = _distance(truth, z_ref)[stop:]
        band = BAND * float(np.abs(d - d[-5:].mean()).max())
        row["settling"] = {"hold_frames": len(truth) - stop,
                           **{m.label: (settling_frames(rolled[m.label], z_ref, stop, band)
                                        if np.isfinite(rolled[m.label]).all() else None) for m in methods},
                           "extracted": settling_frames(truth, z_ref, stop, band)}
    return row


def held_out(methods, data) -> list[dict]:
    """Per capture: each method's free rollout over the held-out part, from the true state at
    its start, against the extracted latents; beside z_ref and the last training latent held."""
    return [_compare(methods, s.name, s.features[s.split:], s.latents[s.split:], s.latents[s.split],
                     s.latents[s.split] - s.latents[s.split - 1], s.features[:s.split], HELD, s.latents[s.split - 1])
            for s in data.sequences]


def mocap(methods, mocap_data) -> list[dict]:
    """Per mocap capture (the character performing a CMU clip in the studio, so the garment's
    truth is known; none of it trained anything): each method's free rollout over the whole
    capture from its first frame, where the studio's preroll has left the cloth at rest (v = 0),
    beside z_ref and that first latent held."""
    return [_compare(methods, s.name, s.features, s.latents, s.latents[0], np.zeros_like(s.latents[0]), None,
                     FIRST, s.latents[0]) for s in mocap_data.sequences]


def training_norm(data) -> float:
    """The largest |z| of the training parts' extracted latents."""
    return float(max(np.linalg.norm(s.latents[: s.split], axis=1).max() for s in data.sequences))


def mocap_goals(rows, norm: float) -> list[dict]:
    """Per mocap capture, the issue's goals for the full model: >= 20 % lower latent MSE than
    z_ref and than the pose-window regressor, no worse than direct prediction, max |z| within
    1.25x the training latents' largest, settling within 30 % of the garment's own."""
    out = []
    for r in rows:
        mse = r["mse"]
        goal = {"capture": r["capture"],
                "vs_static": 1 - mse[FULL] / mse[STATIC],
                "vs_mean": 1 - mse[FULL] / mse[MEAN] if MEAN in mse else None,
                "vs_window": 1 - mse[FULL] / mse[ablations.LABELS["window"]] if ablations.LABELS["window"] in mse else None,
                "vs_direct": 1 - mse[FULL] / mse[ablations.LABELS["direct"]] if ablations.LABELS["direct"] in mse else None,
                "max_norm_ratio": r["max_norm_z"][FULL] / norm}
        settle = r.get("settling")
        goal["settling_ratio"] = (settle[FULL] / settle["extracted"] if settle and settle.get(FULL) is not None
                                  and settle["extracted"] > 0 else None)
        goal["met"] = (goal["vs_static"] >= 0.2 and (goal["vs_window"] is None or goal["vs_window"] >= 0.2)
                       and (goal["vs_direct"] is None or goal["vs_direct"] >= 0.0) and goal["max_norm_ratio"] <= 1.25
                       and (goal["settling_ratio"] is None or abs(goal["settling_ratio"] - 1) <= 0.3))
        out.append(goal)
    return out


def _looped(data, frames):
    looped = np.concatenate([s.features for s in data.sequences])
    return np.tile(looped, (-(-frames // len(looped)), 1))[:frames]


# (stiffness, damping, pose) beyond [0, 4] where artists push: a stiff spring, no damping, both.
EXTREME_GAINS = ((10.0, 1.0, 1.0), (1.0, 0.0, 1.0), (10.0, 0.0, 4.0))


def stability(methods, data, frames: int = 20000, gains=(0.0, 2.0, 4.0)) -> list[dict]:
    """Per method, max |z| over `frames`-long rollouts on the captures' motions looped: for
    every combination of the three gains from `gains` and the EXTREME_GAINS where the method
    has gains, overall and with the spring on (with no spring nothing pulls z back, so it
    drifts by design)."""
    looped = _looped(data, frames)
    rows = []
    for m in methods:
        combos = [*itertools.product(gains, repeat=3), *EXTREME_GAINS] if m.has_gains else [(1.0, 1.0, 1.0)]
        worst, worst_sprung, diverged = 0.0, 0.0, 0
        for k, d, p in combos:
            r = m.rollout(looped, m.dynamics.z_ref if m.has_gains else data.sequences[0].latents[0],
                          stiffness=k, damping=d, pose=p)
            if r is None:
                diverged += 1
                continue
            peak = float(np.linalg.norm(r[0], axis=1).max())
            worst = max(worst, peak)
            if k > 0:
                worst_sprung = max(worst_sprung, peak)
        rows.append({"method": m.label, "frames": frames, "rollouts": len(combos), "diverged": diverged,
                     "max_norm_z": worst, "max_norm_z_spring_on": worst_sprung if m.has_gains else worst})
    return rows


def cross_driving(methods, clips) -> list[dict]:
    """Each method driven by mocap nobody here made, from z_ref: stability and jitter per clip."""
    rows = []
    for clip in clips:
        motion = read_bvh(clip)
        f = pose_features(motion, methods[0].dynamics.joint_groups_for(motion.joint_names),
                          fps=methods[0].dynamics.frame_rate)
        row = {"clip": str(clip), "frames": len(f)}
        for m in methods:
            r = m.rollout(f, methods[0].dynamics.z_ref)
            row[m.label] = None if r is None else {"max_norm_z": float(np.linalg.norm(r[0], axis=1).max()),
                                                   "jitter": _jitter(r[0])}
        rows.append(row)
    return rows


def gains(dyn, data) -> dict:
    """Paper §4.2 on the trained model, over the captures' whole motions from rest: spring x2 vs
    x0.5 (mean |z - z_ref|), damping x2 vs x0.5 (mean |v|), pose x2 vs x0.5 (frames until
    |z - z_0| first reaches half its peak after the motion starts)."""

    def over_all(fn, **g):
        return float(np.mean([fn(dyn.rollout(features=s.features, init="rest", stiffness=g.get("stiffness", 1.0),
                                              damping=g.get("damping", 1.0), pose_response=g.get("pose", 1.0)))
                              for s in data.sequences]))

    dist = lambda r: np.linalg.norm(r.z - dyn.z_ref, axis=1).mean()
    speed = lambda r: np.linalg.norm(r.v, axis=1).mean()

    def response(r):
        d = np.linalg.norm(r.z - r.z[0], axis=1)
        return float(np.argmax(d >= 0.5 * d.max())) if d.max() > 0 else 0.0

    return {"spring": {"x0.5": over_all(dist, stiffness=0.5), "x2": over_all(dist, stiffness=2.0)},
            "damping": {"x0.5": over_all(speed, damping=0.5), "x2": over_all(speed, damping=2.0)},
            "pose": {"x0.5": over_all(response, pose=0.5), "x2": over_all(response, pose=2.0)}}


def for_trained(model) -> Dynamics:
    """A PyTorch LatentDynamics just trained, as the core rolls it out."""
    return Dynamics(model.to_core(), trained=True)


def held_out_lines(rows) -> list[str]:
    return [f"held out {_name(r['capture'])}: model {r['mse'][FULL]:.4f}, static z_ref "
            f"{r['mse'][STATIC]:.4f} ({r['frames']} frames)" for r in rows]


def held_out_summary(rows) -> str:
    """One line for a model file's note."""
    return ", ".join(f"{_name(r['capture'])} {r['mse'][FULL]:.3f} (static z_ref {r['mse'][STATIC]:.3f})" for r in rows)


def _name(path: str) -> str:
    return str(path).rstrip("/").rsplit("/", 1)[-1]
