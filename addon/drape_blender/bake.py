"""The bake: sample the armature's evaluated pose over a frame range at the model's frame rate,
roll the latent dynamics out in the core, and write z_t as keys on the avatar object's custom
property drape_z, one key at every scene frame of the range (the rollout's steps interpolated
linearly where the scene's rate is not the model's). Nothing is written until the rollout has
succeeded, so a cancelled or failed bake leaves the previous one as it was.

The latent velocity is not stored: both integrators step z_{t+1} = z_t + v_{t+1}, so the
velocity at a step is the change of z over it, which the z curves already hold (and a hand
edit of z carries into it).

A bake whose first frame lies inside the last bake (at least one model step after its first
frame) continues from the baked state there: z keyed at that frame and the velocity from z one
model step before, reading HISTORY_STEPS model steps of pose before it so the pose features'
finite differences match the full bake's. Otherwise it starts from the chosen initial state
and replaces the previous bake."""
import bpy
import numpy as np

from . import animation, armature, avatar_file, follow
from .core import DrapeError
from .properties import LATENT_PROPERTY

HISTORY_STEPS = 8  # more than the 3 frames the pose features' differences reach back
_ACTION_NAME = "Drape latent"


def scene_fps(scene) -> float:
    return scene.render.fps / scene.render.fps_base


class BakeJob:
    def __init__(self, scene, avatar_obj):
        settings = avatar_obj.drape
        if not settings.is_avatar:
            raise DrapeError(f"'{avatar_obj.name}' is not a Drape avatar")
        if settings.armature is None:
            raise DrapeError(f"avatar '{avatar_obj.name}' has no armature")
        follow.check(avatar_obj)
        start, end = settings.frame_start, settings.frame_end
        if end <= start:
            raise DrapeError(f"empty frame range {start}..{end}: the end must come after the start")
        self.scene, self.avatar, self.settings = scene, avatar_obj, settings
        self.dynamics = avatar_file.model_of(avatar_obj).require_dynamics()
        self.rig = armature.rig_from_armature(settings.armature)
        # Resolved now, so a skeleton the model cannot read fails before any sampling.
        self.groups = self.dynamics.joint_groups_for(
            self.rig.joint_names, bpy.path.abspath(settings.joint_map) if settings.joint_map else None)
        self.step = scene_fps(scene) / self.dynamics.frame_rate  # scene frames per model step

        self.resume_state = None
        first = start
        if settings.has_bake() and abs(settings.baked_step - self.step) < 1e-6 and \
                settings.baked_start + self.step - 1e-6 <= start <= settings.baked_end + 1e-6:
            self.resume_state = self._baked_state(start)
            history = min(HISTORY_STEPS, int(np.floor((start - settings.baked_start) / self.step + 1e-6)))
            first = start - history * self.step
        self.history = int(round((start - first) / self.step))
        # Model steps from `first` until one reaches the last scene frame.
        count = int(np.ceil((end - first) / self.step - 1e-6)) + 1
        self.frames = first + self.step * np.arange(count)
        self.key_frames = np.arange(start, end + 1, dtype=np.float64)
        self.sampler = armature.PoseSampler(scene, settings.armature, self.frames)

    def _baked_state(self, frame):
        """(z, v) at `frame` from the z curves: v is z's change over the model step before it."""
        z, z_before = [], []
        for i in range(self.dynamics.latent_dim):
            curve = animation.find_fcurve(self.avatar, f'["{LATENT_PROPERTY}"]', i)
            if curve is None:
                raise DrapeError(f"the earlier bake's curve {LATENT_PROPERTY}[{i}] is missing; "
                                 "bake from the start instead")
            z.append(curve.evaluate(frame))
            z_before.append(curve.evaluate(frame - self.step))
        z, z_before = np.array(z, dtype=np.float32), np.array(z_before, dtype=np.float32)
        return z, z - z_before

    @property
    def progress(self) -> float:
        return self.sampler.done / len(self.frames)

    def sample(self, count: int) -> int:
        """Samples up to `count` more frames; returns how many remain."""
        return self.sampler.sample(count)

    def release(self):
        """Puts the scene back as sampling found it (the current frame, the hidden meshes)."""
        self.sampler.release()

    def rollout(self):
        """The rolled-out z at the model steps from the bake's start on."""
        motion = self.sampler.motion(self.rig, 1.0 / self.dynamics.frame_rate)
        features = self.dynamics.features(motion, self.groups)[self.history:]
        s = self.settings
        if self.resume_state is not None:
            init, velocity = self.resume_state
        else:
            init, velocity = s.init_spec(), None
        result = self.dynamics.rollout(features=features, init=init, velocity=velocity, stiffness=s.stiffness,
                                       damping=s.damping, pose_response=s.pose_response)
        return result.z

    def commit(self, z):
        """Writes the keys at every scene frame of the range. Resuming replaces keys inside the
        range only; a fresh bake replaces the previous bake entirely."""
        z = self.at_scene_frames(z)
        frames = self.key_frames
        lo, hi = frames[0], frames[-1]
        before = {}
        try:
            self._write(frames, lo, hi, z, before)
        except Exception:
            for curve, keys in before.items():  # put the previous bake back
                animation.write_keys(curve, keys[:, 0], keys[:, 1])
            raise
        s = self.settings
        if self.resume_state is not None:
            s.baked_start, s.baked_end = min(s.baked_start, lo), max(s.baked_end, hi)
        else:
            s.baked_start, s.baked_end = lo, hi
        s.baked_step = self.step

    def at_scene_frames(self, values):
        """The rollout's per-step values, linearly interpolated at the scene frames."""
        steps = (self.key_frames - self.frames[self.history]) / self.step
        k = np.clip(np.floor(steps + 1e-9).astype(np.int64), 0, len(values) - 1)
        u = (steps - k)[:, None]
        nxt = np.minimum(k + 1, len(values) - 1)
        return ((1 - u) * values[k] + u * values[nxt]).astype(np.float32)

    def _write(self, frames, lo, hi, z, before):
        d = z.shape[1]
        if LATENT_PROPERTY not in self.avatar or len(self.avatar[LATENT_PROPERTY]) != d:
            self.avatar[LATENT_PROPERTY] = [0.0] * d
        curves = animation.ensure_fcurves(self.avatar, _ACTION_NAME, f'["{LATENT_PROPERTY}"]', d, "Drape latent z")
        for i, curve in enumerate(curves):
            before[curve] = animation.read_keys(curve)
            new_frames, new_values = frames, z[:, i]
            if self.resume_state is not None:
                old = before[curve]
                keep = old[(old[:, 0] < lo - 1e-4) | (old[:, 0] > hi + 1e-4)]
                new_frames = np.concatenate([keep[:, 0], frames])
                new_values = np.concatenate([keep[:, 1], z[:, i]])
                order = np.argsort(new_frames, kind="stable")
                new_frames, new_values = new_frames[order], new_values[order]
            animation.write_keys(curve, new_frames, new_values)

    def run(self):
        """The whole bake at once (scripts, batch jobs)."""
        try:
            self.sample(len(self.frames))
            z = self.rollout()
        finally:
            self.release()
        self.commit(z)
        return len(self.key_frames)
