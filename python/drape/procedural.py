"""Drape's own default skeleton and motions, made from code (no external assets).

Y-up, metres, the character faces +Z and its left is +X; the rest pose is a T-pose with every
local rotation at identity, as in BVH.
"""
from __future__ import annotations

import numpy as np

from . import _core

# name, parent, offset from the parent
_JOINTS = [
    ("hips", None, (0.0, 0.95, 0.0)),
    ("spine", "hips", (0.0, 0.10, 0.0)),
    ("chest", "spine", (0.0, 0.16, 0.0)),
    ("neck", "chest", (0.0, 0.20, 0.0)),
    ("head", "neck", (0.0, 0.10, 0.0)),
    *[j for side, s in (("L", 1.0), ("R", -1.0)) for j in (
        (f"shoulder.{side}", "chest", (s * 0.06, 0.14, 0.0)),
        (f"upper_arm.{side}", f"shoulder.{side}", (s * 0.12, 0.0, 0.0)),
        (f"lower_arm.{side}", f"upper_arm.{side}", (s * 0.28, 0.0, 0.0)),
        (f"hand.{side}", f"lower_arm.{side}", (s * 0.25, 0.0, 0.0)),
        (f"upper_leg.{side}", "hips", (s * 0.09, -0.06, 0.0)),
        (f"lower_leg.{side}", f"upper_leg.{side}", (0.0, -0.42, 0.0)),
        (f"foot.{side}", f"lower_leg.{side}", (0.0, -0.42, 0.0)),
        (f"toe.{side}", f"foot.{side}", (0.0, -0.06, 0.12)),
    )],
]
JOINT_NAMES = [j[0] for j in _JOINTS]
PARENTS = np.array([-1 if p is None else JOINT_NAMES.index(p) for _, p, _ in _JOINTS], dtype=np.int32)
OFFSETS = np.array([o for _, _, o in _JOINTS], dtype=np.float64)
MOTIONS = ("walk_turn_stop", "circle_walk", "spin_stop")


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _gait(t: np.ndarray, amp: np.ndarray, heading: np.ndarray, speed: np.ndarray, fps: float,
          start=(0.0, 0.0), cadence: np.ndarray | float = 0.95, run: np.ndarray | float = 0.0) -> _core.Motion:
    """A walking gait whose stride amplitude (0: standing), heading (radians about +Y, 0 facing
    +Z) and ground speed (m/s) follow the given curves, one value per frame; `cadence` in
    strides per second, `run` from 0 (a walk) to 1 (a run: longer strides, deeper knees, bent
    arms, a forward lean), either a constant or a curve."""
    phase = 2 * np.pi * np.cumsum(cadence * amp) / fps
    s, c = np.sin(phase), np.cos(phase)
    run = np.broadcast_to(run, t.shape)

    rotvec = np.zeros((len(t), len(JOINT_NAMES), 3))
    j = JOINT_NAMES.index
    for side, sign in (("L", 1.0), ("R", -1.0)):
        swing = sign * s
        rotvec[:, j(f"upper_leg.{side}"), 0] = -(0.45 + 0.25 * run) * amp * swing - 0.2 * run * amp
        rotvec[:, j(f"lower_leg.{side}"), 0] = (amp * (0.35 + 0.35 * np.sin(phase * sign + 1.3 * sign)) + 0.02
                                                + 0.5 * run * amp * (1 + np.sin(phase * sign + 1.3 * sign)))
        rotvec[:, j(f"foot.{side}"), 0] = -0.15 * amp * swing
        rotvec[:, j(f"upper_arm.{side}"), 2] = -sign * 1.25  # arms down from the T-pose
        rotvec[:, j(f"upper_arm.{side}"), 0] = (0.35 + 0.25 * run) * amp * swing
        rotvec[:, j(f"lower_arm.{side}"), 1] = sign * (0.25 + 0.2 * amp * (1 + swing) + 0.9 * run * amp)
    rotvec[:, j("spine"), 1] = 0.12 * amp * s
    rotvec[:, j("spine"), 0] = 0.15 * run * amp
    rotvec[:, j("chest"), 1] = 0.08 * amp * s
    rotvec[:, j("head"), 1] = -0.1 * amp * s

    rotations = _core.quat_from_rotvec(rotvec)
    # The pelvis: heading about +Y, then a little sway.
    sway = np.stack([0.03 * amp * np.cos(2 * phase), -0.08 * amp * s, 0.04 * amp * s], axis=-1)
    yaw = np.zeros((len(t), 3))
    yaw[:, 1] = heading
    rotations[:, 0] = _core.quat_multiply(_core.quat_from_rotvec(yaw), _core.quat_from_rotvec(sway))

    translations = np.broadcast_to(OFFSETS, rotations.shape[:2] + (3,)).copy()
    forward = np.stack([np.sin(heading), np.zeros_like(t), np.cos(heading)], axis=-1)
    translations[:, 0] = OFFSETS[0] + np.cumsum(speed[:, None] * forward, axis=0) / fps
    translations[:, 0, 0] += start[0]
    translations[:, 0, 2] += start[1]
    translations[:, 0, 1] += (0.025 + 0.05 * run) * amp * c * c
    return _core.Motion(JOINT_NAMES, PARENTS, OFFSETS, rotations, translations, 1.0 / fps)


# Each default motion ends with a move unlike the ones before it, then a held pose: captures
# train on their first 70 % and hold out the rest (training.dynamics), so the held-out part
# tests new motion and then the settling. Every motion ends facing where it started (+Z), the
# way the fixed frontal camera saw the first frame.

def _pulse(t: np.ndarray, start: float, end: float) -> np.ndarray:
    """A smooth bump over [start, end]: 0 outside, 1 at its middle."""
    return np.clip(np.sin(np.pi * np.clip((t - start) / (end - start), 0, 1)), 0, None)


# (start s, end s, label) of each motion's moves, for plots.
PHASES = {
    "walk_turn_stop": [(1.0, 8.0, "walk"), (3.5, 5.0, "turn left"), (9.4, 10.9, "turn back")],
    "circle_walk": [(1.0, 8.5, "walk a lap"), (9.3, 10.8, "march")],
    "spin_stop": [(1.0, 3.0, "spin left"), (7.9, 9.2, "spin right")],
}


def walk_turn_stop(fps: float = 30.0, seconds: float = 13.0) -> _core.Motion:
    """Stand, walk (turning 90 degrees left midway), slow to a stop and hold; held out: turn
    back 90 degrees to the right on the spot, and hold still while the skirt settles."""
    t = np.arange(int(round(seconds * fps)) + 1) / fps
    # Walking amplitude: ramps up at 1 s, down from 7 s to 8 s, zero after; small steps while
    # turning back at 9.4-10.9 s.
    amp = _smoothstep(t - 1.0) * (1.0 - _smoothstep(t - 7.0)) + 0.35 * _pulse(t, 9.4, 10.9)
    walking = _smoothstep(t - 1.0) * (1.0 - _smoothstep(t - 7.0))
    heading = 0.5 * np.pi * (_smoothstep((t - 3.5) / 1.5) - _smoothstep((t - 9.4) / 1.5))
    return _gait(t, amp, heading, 1.25 * walking, fps)


def circle_walk(fps: float = 30.0, seconds: float = 13.0) -> _core.Motion:
    """Stand, walk once around a circle of radius 1 m (so a fixed ring of cameras keeps the
    character in view) and stop; held out: march on the spot, then hold."""
    t = np.arange(int(round(seconds * fps)) + 1) / fps
    walking = _smoothstep(t - 1.0) * (1.0 - _smoothstep(t - 7.5))
    amp = walking + 0.7 * _pulse(t, 9.3, 10.8)
    speed = walking * (2 * np.pi / (np.sum(walking) / fps))  # about 0.9 m/s, exactly one lap of 2 pi m
    heading = np.cumsum(speed) / fps  # one radian per metre walked, curving towards +X
    # Start on the circle's rim, facing along it, so that its centre is the origin.
    return _gait(t, amp, heading, speed, fps, start=(-1.0, 0.0))


def spin_stop(fps: float = 30.0, seconds: float = 11.0) -> _core.Motion:
    """Stand, spin two full turns to the left in two seconds, stop sharply and hold (what makes
    a skirt swing out and settle); held out: one quicker turn to the right, then hold."""
    t = np.arange(int(round(seconds * fps)) + 1) / fps
    heading = 4 * np.pi * _smoothstep((t - 1.0) / 2.0) - 2 * np.pi * _smoothstep((t - 7.9) / 1.3)
    amp = 0.35 * (_pulse(t, 1.0, 3.0) + _pulse(t, 7.9, 9.2))  # small steps while turning
    return _gait(t, amp, heading, np.zeros_like(t), fps)


def make(name: str, fps: float = 30.0) -> _core.Motion:
    if name not in MOTIONS:
        raise _core.DrapeError(f"unknown procedural motion '{name}'; known: {', '.join(MOTIONS)}")
    return {"walk_turn_stop": walk_turn_stop, "circle_walk": circle_walk, "spin_stop": spin_stop}[name](fps)
