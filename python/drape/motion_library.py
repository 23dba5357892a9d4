"""The studio's motion library: Drape's procedural gait performed as real people move (varied
speeds, cadences, runs, turns and stops, abrupt or gentle) with the small noise of real capture,
and the animations that ship inside two shared rigs played in turn, so that the dynamics train
on motion like what artists drive them with.

Each medley is a seeded sequence of segments; `make(name)` rebuilds every motion exactly. The noise is
white per joint and frame, its size per joint group fitted once so that the library's pose
features match the CMU clips' (`fit_noise`, command in docs/motion-library.md): at 30 fps real
capture's jerk is mostly that noise. The CMU clips themselves never train: they are the test set.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import _core, procedural

FPS = 30.0
KINDS = ("stand", "walk", "run", "turn", "march")

# Noise per joint group, radians per axis and frame at 30 fps: `fit_noise` on the eight CMU
# clips of ../shared/data/mocap (docs/motion-library.md has the command and the match).
NOISE = {
    "left_upper_leg": 0.00712, "right_upper_leg": 0.00659, "left_lower_leg": 0.0015, "right_lower_leg": 0.00206,
    "left_foot": 0.00685, "right_foot": 0.01317, "left_upper_arm": 0.00251, "right_upper_arm": 0.00257,
    "left_lower_arm": 0.00242, "right_lower_arm": 0.0019, "left_wrist": 0.00571, "right_wrist": 0.00485,
    "core": 0.00368, "head": 0.00343,
}
ARENA = 1.5  # metres: walks and runs steer back towards the centre beyond this, so cameras keep them


@dataclass(frozen=True)
class Segment:
    kind: str        # one of KINDS
    seconds: float
    speed: float     # m/s over the ground (walk, run)
    cadence: float   # strides per second
    turn: float      # heading change over the segment, radians (left positive)
    blend: float     # seconds of the transition into this segment (short: an abrupt change)


def medley(seed: int, seconds: float = 20.0) -> list[Segment]:
    """Segments filling `seconds`, drawn from `seed`: mostly walking, with runs, turns on the
    spot, marches and held poses in between."""
    rng = np.random.default_rng(seed)
    out, total = [Segment("stand", 1.0, 0.0, 0.95, 0.0, 0.3)], 1.0
    while total < seconds:
        kind = str(rng.choice(KINDS, p=[0.15, 0.35, 0.2, 0.2, 0.1]))
        length = float(rng.uniform(0.8, 2.5) if kind in ("stand", "turn") else rng.uniform(1.5, 4.0))
        speed = {"walk": rng.uniform(0.6, 1.6), "run": rng.uniform(2.0, 3.2)}.get(kind, 0.0)
        cadence = {"walk": rng.uniform(0.8, 1.1), "run": rng.uniform(1.25, 1.5), "march": rng.uniform(0.9, 1.3),
                   "turn": rng.uniform(0.9, 1.2)}.get(kind, 0.95)
        turn = {"turn": rng.choice([-1, 1]) * rng.uniform(0.5, 2.5) * np.pi,
                "walk": rng.normal(0.0, 0.8), "run": rng.normal(0.0, 0.6)}.get(kind, 0.0)
        out.append(Segment(kind, length, float(speed), float(cadence), float(turn), float(rng.uniform(0.15, 0.8))))
        total += length
    return out


def _curves(segments: list[Segment], fps: float):
    """Per-frame targets (stride amplitude, run share, speed, cadence, heading rate), each
    segment's values eased in over its blend time."""
    amp_of = {"stand": 0.0, "walk": 1.0, "run": 1.25, "turn": 0.35, "march": 0.75}
    rows = []
    for s in segments:
        n = max(1, int(round(s.seconds * fps)))
        rows.append((n, s.blend, [amp_of[s.kind], 1.0 if s.kind == "run" else 0.0, s.speed, s.cadence, s.turn / s.seconds]))
    frames = sum(n for n, _, _ in rows)
    curves = np.zeros((frames, 5))
    value, k = np.array(rows[0][2]), 0
    for n, blend, target in rows:
        target = np.array(target)
        ease = procedural._smoothstep(np.arange(1, n + 1) / max(1.0, blend * fps))[:, None]
        curves[k:k + n] = value + (target - value) * ease
        value, k = curves[k + n - 1], k + n
    return curves


def _steer(speed: np.ndarray, turn_rate: np.ndarray, fps: float):
    """Heading and ground path: the planned turn rate, plus a pull towards the centre wherever
    the character is farther than ARENA from it."""
    heading, pos = np.zeros(len(speed)), np.zeros(2)
    h = 0.0
    for i in range(len(speed)):
        rate = turn_rate[i]
        r = np.hypot(*pos)
        if r > ARENA and speed[i] > 0:
            to_centre = np.arctan2(-pos[0], -pos[1])
            rate += 2.5 * np.angle(np.exp(1j * (to_centre - h))) * min(1.0, (r - ARENA) / 0.5)
        h += rate / fps
        heading[i] = h
        pos += speed[i] / fps * np.array([np.sin(h), np.cos(h)])
    return heading


def perform(segments: list[Segment], fps: float = FPS, noise_seed: int | None = 0,
            noise: dict | None = None) -> _core.Motion:
    """The segments as a motion of Drape's skeleton, with capture noise drawn from `noise_seed`
    (None: none)."""
    c = _curves(segments, fps)
    amp, run, speed, cadence, turn_rate = c.T
    t = np.arange(len(c)) / fps
    heading = _steer(speed, turn_rate, fps)
    motion = procedural._gait(t, amp, heading, speed, fps, cadence=cadence, run=run)
    return motion if noise_seed is None else with_noise(motion, noise_seed, NOISE if noise is None else noise)


# Slow posture changes (gestures, a bent knee, a lean) on top of the gait: radians per axis,
# per kind of joint, changing over about a second. Real performers differ from a T-pose's
# limbs far more than the bare gait does (|xi| in docs/motion-library.md).
GESTURE = {"arm": 0.35, "hand": 0.35, "leg": 0.15, "foot": 0.12, "core": 0.1, "head": 0.15}
GESTURE_SECONDS = 0.6
BURSTS = 1.1  # spread of the noise envelope's logarithm


def _gesture_kind(joint: str) -> str:
    base = joint.split(".")[0]
    return {"shoulder": "arm", "upper_arm": "arm", "lower_arm": "arm", "hand": "hand", "upper_leg": "leg",
            "lower_leg": "leg", "foot": "foot", "toe": "foot", "neck": "head", "head": "head"}.get(base, "core")


def with_noise(motion: _core.Motion, seed: int, noise: dict, gestures: bool = True) -> _core.Motion:
    """The motion (of any skeleton the joint groups know) with slow posture changes (GESTURE;
    `gestures` False: none) and capture noise on each grouped joint: white, `noise[group]`
    radians per axis where its envelope is 1."""
    from .motion import joint_groups
    rng = np.random.default_rng(seed)
    grouping = joint_groups(motion.joint_names)
    names = list(motion.joint_names)
    groups = {g: [names[j] for j in grouping.joints_in(k)] for k, g in enumerate(_core.GROUP_NAMES)}
    rot = np.array(motion.rotations)
    frames = len(rot)
    width = GESTURE_SECONDS / motion.frame_time
    kernel = np.exp(-0.5 * (np.arange(-3 * width, 3 * width + 1) / width) ** 2)
    kernel /= np.sqrt((kernel ** 2).sum())  # unit variance after filtering white noise
    for group, joints in groups.items():
        # The noise's size wanders (log-normal, over about a second, one per group): real
        # capture is clean for a while, then noisy in bursts (occlusions, fast moves).
        envelope = np.exp(BURSTS * np.convolve(rng.normal(0.0, 1.0, frames + len(kernel) - 1), kernel, mode="valid"))
        for name in joints:
            j = names.index(name)
            slow = np.stack([np.convolve(rng.normal(0.0, 1.0, frames + len(kernel) - 1), kernel, mode="valid")
                             for _ in range(3)], axis=-1) * (GESTURE[_gesture_kind(name)] if gestures else 0.0)
            kick = rng.normal(0.0, noise.get(group, 0.0), (frames, 3)) * envelope[:, None]
            rot[:, j] = _core.quat_multiply(rot[:, j], _core.quat_from_rotvec(slow + kick))
    return _core.Motion(motion.joint_names, motion.parents, motion.offsets, rot, np.array(motion.translations),
                        motion.frame_time)


MEDLEYS = {f"medley_{k:02d}": k for k in range(8)}  # name -> seed

# The animations that ship inside the shared rigs (../shared/data/rigs; not Drape's, never
# copied here), played one after another on their own skeleton: the studio retargets them onto
# the character as it does any BVH. Mannequiny's dash carries the character 4 m, so it turns on
# the spot (an idle, turned) and dashes back; the studio films that one from farther away
# (example_model.CAPTURE_RING_RADIUS). Game clips are keyed by hand,
# so capture noise (no gestures: they have their own) is added as for the medleys.
SHARED_RIGS = Path(__file__).resolve().parents[3] / "shared" / "data" / "rigs"
RIG_CLIPS = {  # file, [(clip, times played, turn over it in radians)]
    "mannequiny_clips": ("mannequiny-0.3.0.glb", [
        ("idle", 2, 0.0), ("run", 8, 0.0), ("idle", 1, 0.0), ("dash", 1, 0.0), ("idle", 2, np.pi), ("dash", 1, 0.0),
        ("idle", 2, np.pi), ("idle_to_fight", 1, 0.0), ("fight_idle", 2, 0.0), ("fight_punch", 3, 0.0),
        ("fight_kick", 2, 0.0), ("fight_idle", 1, 0.0), ("air_jump_anticipation", 1, 0.0), ("air_jump", 1, 0.0),
        ("air_land", 1, 0.0), ("idle", 2, 0.0), ("run", 6, 0.0), ("air_jump_anticipation", 1, 0.0),
        ("air_jump", 1, 0.0), ("air_land", 1, 0.0), ("idle", 3, 0.0)]),
    "cesium_walk": ("cesium_man.glb", [("animation_0", 12, 0.0)]),
}
BLEND_SECONDS = 0.2  # each clip eases in from where the one before it ended

LIBRARY = {**{name: ("medley", seed) for name, seed in MEDLEYS.items()},
           **{name: ("rig", k) for k, name in enumerate(RIG_CLIPS)}}


def make(name: str, fps: float = FPS) -> _core.Motion:
    if name not in LIBRARY:
        raise _core.DrapeError(f"unknown library motion '{name}'; known: {', '.join(LIBRARY)}")
    kind, seed = LIBRARY[name]
    if kind == "medley":
        return perform(medley(seed), fps, noise_seed=1000 + seed)
    return with_noise(rig_medley(name, fps), 2000 + seed, NOISE, gestures=False)


def _slerp(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Per row, the rotation a fraction w of the way from a to b (w, x, y, z)."""
    a_inverse = a * np.array([1.0, -1.0, -1.0, -1.0])
    step = _core.rotvec_from_quat(_core.quat_multiply(a_inverse, b))
    return _core.quat_multiply(a, _core.quat_from_rotvec(step * w[..., None]))


def rig_medley(name: str, fps: float = FPS) -> _core.Motion:
    """RIG_CLIPS[name] played in order on the rig's own skeleton: each clip eases in over
    BLEND_SECONDS from the pose the one before it ended in, and its ground path continues from
    where that one left the character, turned by the turns so far (a clip's own turn is eased
    in over its length)."""
    from .motion import read_rig_animations
    file, plan = RIG_CLIPS[name]
    path = SHARED_RIGS / file
    if not path.exists():
        raise _core.DrapeError(f"library motion '{name}' plays the animations of {path}, which is missing")
    _, clips = read_rig_animations(path, fps)
    missing = sorted({clip for clip, _, _ in plan} - set(clips))
    if missing:
        raise _core.DrapeError(f"{path}: has no animation named {', '.join(missing)} (it has {', '.join(clips)})")
    rotations, translations = [], []
    heading, ground = 0.0, None
    for clip, times, turn in plan:
        m = clips[clip]
        rot, tr = np.array(m.rotations), np.array(m.translations)
        if len(rot) > 1 and np.allclose(rot[0], rot[-1], atol=1e-4):
            rot, tr = rot[:-1], tr[:-1]  # a loop's last frame repeats its first
        step = np.diff(tr[:, 0, [0, 2]], axis=0, prepend=tr[:1, 0, [0, 2]])  # no step across a repeat
        rot, tr, step = (np.concatenate([a] * times) for a in (rot, tr, step))
        h = heading + turn * procedural._smoothstep(np.arange(1, len(rot) + 1) / len(rot))
        yaw = np.zeros((len(rot), 3))
        yaw[:, 1] = h
        rot[:, 0] = _core.quat_multiply(_core.quat_from_rotvec(yaw), rot[:, 0])  # the root is joint 0
        turned = np.stack([np.cos(h) * step[:, 0] + np.sin(h) * step[:, 1],
                           -np.sin(h) * step[:, 0] + np.cos(h) * step[:, 1]], axis=-1)
        start = tr[0, 0, [0, 2]] if ground is None else ground
        tr[:, 0, [0, 2]] = start + np.cumsum(turned, axis=0)
        heading, ground = float(h[-1]), tr[-1, 0, [0, 2]]
        if rotations:  # the pose eases in from the last one
            n = min(len(rot), max(1, int(round(BLEND_SECONDS * fps))))
            w = np.repeat(procedural._smoothstep(np.arange(1, n + 1) / n)[:, None], rot.shape[1], axis=1)
            last = np.broadcast_to(rotations[-1][-1], rot[:n].shape)
            rot[:n] = _slerp(last.reshape(-1, 4), rot[:n].reshape(-1, 4), w.reshape(-1)).reshape(rot[:n].shape)
            tr[:n] = translations[-1][-1] + (tr[:n] - translations[-1][-1]) * w[..., None]
        rotations.append(rot)
        translations.append(tr)
    m = clips[plan[0][0]]
    return _core.Motion(m.joint_names, m.parents, m.offsets, np.concatenate(rotations), np.concatenate(translations),
                        1.0 / fps)


# --- fitting the noise and comparing distributions ------------------------------------------

KIND_NAMES = ("|xi|", "|omega|", "|alpha|", "|eta|")


def percentiles(features: np.ndarray, q=(50, 90, 99)) -> np.ndarray:
    """(4 kinds, len(q)): percentiles of each group's mean magnitudes of xi, omega, alpha, eta,
    over frames and groups."""
    g = np.abs(features[:, :84].reshape(len(features), 14, 6)[:, :, :4])
    return np.stack([np.percentile(g[:, :, k], q) for k in range(4)])


def group_medians(features: np.ndarray, kind: int) -> np.ndarray:
    """(14,) per group, the median of one kind's mean magnitude over frames."""
    return np.median(np.abs(features[:, :84].reshape(len(features), 14, 6)[:, :, kind]), axis=0)


def fit_noise(reference: np.ndarray, fps: float = FPS, seeds=tuple(MEDLEYS.values()), rounds: int = 3) -> dict:
    """Per group, the noise that gives the library the reference's median jerk (|eta|). Jerk at
    30 fps grows about linearly with white noise, so each round scales the noise by the ratio
    of the medians; the motion's own jerk makes it a few rounds rather than one."""
    from .motion import pose_features
    noise = {g: 0.01 for g in NOISE}
    for _ in range(rounds):
        library = np.concatenate([pose_features(perform(medley(s), fps, noise_seed=1000 + s, noise=noise), "drape",
                                                fps=fps) for s in seeds])
        scale = group_medians(reference, 3) / np.maximum(group_medians(library, 3), 1e-9)
        noise = {g: noise[g] * float(k) for g, k in zip(_core.GROUP_NAMES, scale)}
    return {g: round(v, 5) for g, v in noise.items()}
