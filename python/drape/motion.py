"""Motion I/O and pose features, over the core's implementations."""
from __future__ import annotations

import json
import os
from typing import Mapping, Sequence, Union

import numpy as np

from . import _core

GroupSpec = Union[None, str, Mapping[str, Sequence[str]], _core.JointGroups]


def read_bvh(path: os.PathLike | str, drop_reference_frame: bool = True) -> _core.Motion:
    """Reads a BVH file (any channel order, End Sites, root or per-joint translation).

    Some converters (CMU's MotionBuilder-friendly BVH among them) put a reference pose before
    the clip, which would hit the dynamics as a violent first step; with
    `drop_reference_frame` such a frame is dropped (see Motion.starts_with_reference_frame)."""
    motion = _core.read_bvh(os.fspath(path))
    if drop_reference_frame and motion.starts_with_reference_frame():
        motion = motion.drop_leading_frames(1)
    return motion


def read_rig(path: os.PathLike | str) -> _core.Rig:
    """Reads a rigged character from glTF (.glb, or .gltf with its buffers beside it): joints at
    their bind pose and the skinned meshes at rest, in rig space (Y up)."""
    return _core.read_rig(os.fspath(path))


def read_rig_animations(path: os.PathLike | str, fps: float = 30.0) -> tuple[_core.Rig, dict[str, _core.Motion]]:
    """The rig of a glTF file and its animations by name, each sampled at `fps` from its first
    key to its last as motion on the rig's skeleton (what retarget and pose features read)."""
    rig, clips = _core.read_rig_animations(os.fspath(path), float(fps))
    named, taken = {}, {name for name, _, _ in clips}
    for name, _, motion in clips:
        unique, k = name, 2
        while unique in named or (unique != name and unique in taken):  # glTF names need not be unique
            unique, k = f"{name}_{k}", k + 1
        named[unique] = motion
    return rig, named


def write_bvh(path: os.PathLike | str, motion: _core.Motion) -> None:
    """Writes a BVH file atomically (root translation, ZXY rotation channels)."""
    _core.write_bvh(os.fspath(path), motion)


def in_joint_order(motion: _core.Motion, joint_names: Sequence[str]) -> _core.Motion:
    """The same motion with its joints listed in `joint_names`' order (a rig's, say; Blender
    lists an armature's bones in its own order). Every joint must be present and each parent
    must still come before its children."""
    names = list(motion.joint_names)
    if list(joint_names) == names:
        return motion
    missing = [n for n in joint_names if n not in names]
    if missing or len(joint_names) != len(names):
        raise _core.DrapeError(f"the motion's joints are not the rig's (missing: {', '.join(missing) or 'none'})")
    order = np.array([names.index(n) for n in joint_names])
    where = np.argsort(order)
    parents = np.asarray(motion.parents)[order]
    parents = np.where(parents < 0, -1, where[np.maximum(parents, 0)]).astype(np.int32)
    if np.any(parents >= np.arange(len(parents))):
        raise _core.DrapeError("in the rig's joint order a parent would follow its child")
    return _core.Motion(list(joint_names), parents, np.asarray(motion.offsets)[order],
                        np.asarray(motion.rotations)[:, order], np.asarray(motion.translations)[:, order],
                        motion.frame_time)


def joint_groups(joint_names: Sequence[str] | _core.Motion, groups: GroupSpec = None) -> _core.JointGroups:
    """Maps joints to the 14 anatomical groups.

    groups: None or "auto" (recognise the skeleton by its joint names), a preset name, a mapping
    {group name: [joint names]}, or a path to a JSON file holding such a mapping.
    """
    if isinstance(groups, _core.JointGroups):
        return groups
    names = list(joint_names.joint_names if isinstance(joint_names, _core.Motion) else joint_names)
    if groups is None:
        return _core.resolve_joint_groups(names, "auto")
    if isinstance(groups, str):
        if groups.endswith(".json"):
            return _core.explicit_joint_groups(names, _read_mapping(groups))
        return _core.resolve_joint_groups(names, groups)
    return _core.explicit_joint_groups(names, {str(k): [str(j) for j in v] for k, v in groups.items()})


def _read_mapping(path: str) -> dict[str, list[str]]:
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except (OSError, ValueError) as e:
        raise _core.DrapeError(f"{path}: cannot read the joint-group mapping ({e})") from None
    if not isinstance(data, dict) or not all(isinstance(v, list) for v in data.values()):
        raise _core.DrapeError(f"{path}: a joint-group mapping is a JSON object of group name -> list of joint names")
    return {str(k): [str(j) for j in v] for k, v in data.items()}


class PoseFeatures(np.ndarray):
    """Pose features that carry the frame rate they were computed at (their finite differences
    depend on it), so a rollout can refuse features of another rate than its model's."""

    def __new__(cls, values, frame_rate: float):
        out = np.asarray(values).view(cls)
        out.frame_rate = float(frame_rate)
        return out

    def __array_finalize__(self, obj):
        self.frame_rate = getattr(obj, "frame_rate", None)


def pose_features(motion: _core.Motion, groups: GroupSpec = None, fps: float | None = None) -> PoseFeatures:
    """(frames, 96) float32 pose features of a motion, resampled to `fps` first when given."""
    if fps is not None and abs(fps - motion.fps) > 1e-9 * fps:
        motion = motion.resample(fps)
    values = _core.pose_features(motion.rotations, motion.parents, joint_groups(motion, groups), motion.frame_time)
    return PoseFeatures(values, 1.0 / motion.frame_time)
