"""The task graph of a shot list: per shot and variant one bake (sequential in time, so one
task that saves its state as it goes), then render tasks of `chunk` frames each that wait for
their bake. Task ids and output paths follow from the shot list alone, so every engine and
every rerun names the same task and the same files."""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from .. import _core
from .shots import Shot, ShotList, Variant


@dataclass(frozen=True)
class Task:
    id: str                      # bake:SHOT:VARIANT, render:SHOT:VARIANT:FIRST-LAST or animate:SHOT:VARIANT
    kind: str                    # "bake" | "render" | "animate"
    shot: Shot
    variant: Variant
    frames: tuple[int, int]      # first and last frame, inclusive
    after: tuple[str, ...] = ()  # ids of the tasks it waits for


@dataclass
class Plan:
    listing: ShotList
    tasks: list[Task]
    errors: dict[str, str]   # shot label -> why it has no tasks (the shot list's and the plan's)

    def folder(self, task: Task) -> Path:
        return self.listing.out / task.shot.name / task.variant.name

    def task(self, task_id: str) -> Task:
        for t in self.tasks:
            if t.id == task_id:
                return t
        known = ", ".join(t.id for t in self.tasks[:3])
        raise _core.DrapeError(f"{self.listing.path}: no task '{task_id}' in its plan (tasks look like {known}, ...)")

    def to_json(self) -> dict:
        return {"shots": str(self.listing.path), "out": str(self.listing.out),
                "tasks": [{"id": t.id, "kind": t.kind, "shot": t.shot.name, "variant": t.variant.name,
                           "frames": list(t.frames), "after": list(t.after)} for t in self.tasks],
                "errors": self.errors}


def _stat(path) -> tuple:
    st = Path(path).stat()
    return str(path), st.st_size, st.st_mtime_ns


def load_avatar(path):
    """The avatar file, read once per process while the file stays as it was (a long-lived farm
    worker sees a replaced file)."""
    return _load_avatar(*_stat(path))


@functools.lru_cache(maxsize=16)
def _load_avatar(path: str, size: int, mtime_ns: int):
    from ..avatar import load
    return load(path)


def shot_motion(shot: Shot):
    """The shot's motion on its avatar's rig at the model's rate (what is baked and rendered)."""
    return _shot_motion(shot, _stat(shot.avatar), _stat(shot.motion))


@functools.lru_cache(maxsize=64)
def _shot_motion(shot: Shot, avatar_stat: tuple, motion_stat: tuple):
    from ..motion import read_bvh
    from ..render_avatar import motion_on_rig
    avatar = load_avatar(shot.avatar)
    return motion_on_rig(read_bvh(str(shot.motion)), avatar.rig, avatar.require_dynamics().frame_rate, shot.groups)


def plan_for_task(listing: ShotList, task_id: str) -> tuple[Plan, Task]:
    """The plan of just the task's shot (what an engine needs to run one task), and the task;
    DrapeError with the shot's own error when it has one."""
    parts = task_id.split(":")
    name = parts[1] if len(parts) >= 3 else ""
    for label, message in listing.errors.items():
        if label == name or label.startswith(name + " (#"):
            raise _core.DrapeError(f"shot {label}: {message}")
    shots = [s for s in listing.shots if s.name == name]
    plan = make_plan(dataclasses.replace(listing, shots=shots or listing.shots, errors={}))
    if name in plan.errors:
        raise _core.DrapeError(f"shot {name}: {plan.errors[name]}")
    return plan, plan.task(task_id)


def make_plan(listing: ShotList) -> Plan:
    """Every valid shot's tasks; a shot whose files cannot be read or whose frames do not fit its
    motion gets an error instead."""
    tasks, errors = [], dict(listing.errors)
    for shot in listing.shots:
        try:
            frames = _frames(shot)
        except (_core.DrapeError, OSError) as e:
            errors[shot.name] = str(e)
            continue
        for variant in shot.variants:
            bake = Task(f"bake:{shot.name}:{variant.name}", "bake", shot, variant, frames)
            tasks.append(bake)
            if shot.render:
                chunks = []
                for first in range(frames[0], frames[1] + 1, listing.chunk):
                    last = min(first + listing.chunk - 1, frames[1])
                    chunks.append(Task(f"render:{shot.name}:{variant.name}:{first}-{last}", "render", shot, variant,
                                       (first, last), (bake.id,)))
                tasks += chunks
                if shot.animation:
                    tasks.append(Task(f"animate:{shot.name}:{variant.name}", "animate", shot, variant, frames,
                                      tuple(c.id for c in chunks)))
    return Plan(listing, tasks, errors)


def _frames(shot: Shot) -> tuple[int, int]:
    if shot.blend is not None:
        return shot.frames
    avatar = load_avatar(shot.avatar)
    if shot.render and avatar.gaussian_model is None:
        raise _core.DrapeError(f"{shot.avatar}: the avatar holds no decoder, so it cannot be rendered; "
                               "set render = false to bake only")
    count = shot_motion(shot).frames
    first, last = shot.frames or (0, count - 1)
    if last >= count:
        raise _core.DrapeError(f"frames {first}-{last}: the motion has {count} frames at the avatar's rate "
                               f"(0-{count - 1})")
    return first, last


@functools.lru_cache(maxsize=256)
def _file_digest(path: str, size: int, mtime_ns: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def file_digest(path) -> str:
    st = Path(path).stat()
    return _file_digest(str(path), st.st_size, st.st_mtime_ns)


def fingerprint(task: Task) -> str:
    """What a task's outputs were made from: its input files' contents and its settings. An
    output whose stored fingerprint differs is stale and is made again."""
    s = task.shot
    parts = {"variant": task.variant.init, "gains": s.gains, "groups": s.groups, "bake_frames": None}
    if s.blend is not None:
        parts.update(blend=file_digest(s.blend), avatar_object=s.avatar_object, bake_frames=list(s.frames))
    else:
        parts.update(avatar=file_digest(s.avatar), motion=file_digest(s.motion), bake_frames=list(_frames(s)))
    if task.kind in ("render", "animate"):
        parts.update(animation=s.animation if task.kind == "animate" else None)
        parts.update(frames=list(task.frames), resolution=list(s.resolution), samples=s.samples, format=s.format,
                     camera=s.camera if s.camera in ("front", "orbit") else file_digest(s.camera))
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:16]


def describe(plan: Plan, done=lambda task: False) -> str:
    """The task graph as `drape batch --plan` prints it: each bake, its render chunks under it."""
    listing = plan.listing
    count = {kind: sum(t.kind == kind for t in plan.tasks) for kind in ("bake", "render", "animate")}
    lines = [f"{listing.path}: {len(listing.shots) + len(listing.errors)} shots, {count['bake']} bake tasks, "
             f"{count['render']} render tasks (chunks of {listing.chunk} frames)"
             + (f", {count['animate']} animations" if count["animate"] else "") + f"; outputs in {listing.out}"]
    width = max((len(t.id) for t in plan.tasks), default=0) + 2
    for task in plan.tasks:
        state = "  (done)" if done(task) else ""
        first, last = task.frames
        if task.kind == "bake":
            what = (f"{task.shot.name}: {task.variant.init}, frames {first}-{last}, "
                    + ", ".join(f"{k} {v:g}" for k, v in task.shot.gains.items()))
            lines.append(f"{task.id:<{width + 2}}{what}{state}")
        elif task.kind == "render":
            lines.append(f"  {task.id:<{width}}frames {first}-{last}, after {', '.join(task.after)}{state}")
        else:
            lines.append(f"  {task.id:<{width}}{task.shot.animation.upper()} of frames {first}-{last}, after its "
                         f"{len(task.after)} render tasks{state}")
    if plan.errors:
        lines.append(f"{len(plan.errors)} shot(s) cannot run:")
        lines += [f"  {label}: {message}" for label, message in plan.errors.items()]
    return "\n".join(lines)
