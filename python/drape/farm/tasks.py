"""Runs one task of a plan by its id: the one implementation that every engine calls (Dask in
process, OpenJD and Flamenco through `drape batch SHOTS --task ID`).

Each output is written whole or not at all (atomic.replacing) and carries the fingerprint of
what it was made from, so a rerun skips a task whose outputs are there and current, and a task
killed halfway leaves nothing that passes for done:
- a bake writes latents.npz (z, v, frame_rate, first_frame, fingerprint) at its end, and every
  `checkpoint` steps latents.checkpoint.npz, from which a rerun continues the rollout exactly;
- a render task writes its frames, then a marker frames/.done-FFFF-LLLL.json; until the marker
  is there the chunk counts as not done, and a rerun renders it again;
- an animation task (after every chunk of its variant) writes SHOT-VARIANT.gif (or .mp4), then
  its marker .done-SHOT-VARIANT.gif.json."""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .. import _core
from ..atomic import replacing
from .plan import Plan, Task, fingerprint, load_avatar, shot_motion

LATENTS = "latents.npz"
CHECKPOINT = "latents.checkpoint.npz"


def run(plan: Plan, task: Task, threads: int = 0) -> dict:
    """Runs `task` unless its outputs are current; returns {"id", "status": "done" | "skipped",
    "note" (where a bake resumed, or ""), "started" (wall clock), "seconds"}. Raises DrapeError
    naming the task when it fails."""
    started, wall = time.perf_counter(), time.time()
    try:
        note = ""
        if is_done(plan, task):
            status = "skipped"
        else:
            # What says "done" goes first: outputs half remade would otherwise pass under the old
            # marker if the settings went back to what it was made with.
            done_file(plan, task).unlink(missing_ok=True)
            if task.kind == "animate":
                _animate(plan, task)
            elif task.shot.blend is not None:
                from . import blender_tasks
                note = blender_tasks.run(plan, task)
            elif task.kind == "bake":
                note = _bake(plan, task, threads)
            else:
                _render(plan, task, threads)
            status = "done"
    except (_core.DrapeError, OSError, ValueError) as e:
        raise _core.DrapeError(f"{task.id}: {e}") from None
    return {"id": task.id, "status": status, "note": note, "started": wall,
            "seconds": round(time.perf_counter() - started, 3)}


def outputs(plan: Plan, task: Task) -> list[Path]:
    """The files that make `task` done (the last one is written last)."""
    folder = plan.folder(task)
    if task.kind == "bake":
        return [folder / ("baked.blend" if task.shot.blend is not None else LATENTS)]
    if task.kind == "animate":
        return [animation(plan, task), marker(plan, task)]
    first, last = task.frames
    ext = task.shot.format
    return [folder / "frames" / f"frame_{f:04d}.{ext}" for f in range(first, last + 1)] + [marker(plan, task)]


def marker(plan: Plan, task: Task) -> Path:
    """The file that says a render chunk or an animation is done (and of what)."""
    if task.kind == "animate":
        return animation(plan, task).with_name(f".done-{animation(plan, task).name}.json")
    first, last = task.frames
    return plan.folder(task) / "frames" / f".done-{first:04d}-{last:04d}.json"


def animation(plan: Plan, task: Task) -> Path:
    return plan.folder(task) / f"{task.shot.name}-{task.variant.name}.{task.shot.animation}"


def stored_fingerprint(path: Path) -> str | None:
    """The fingerprint an output carries (None: missing, damaged or not one of ours, so not done)."""
    try:
        if path.suffix == ".json":
            return str(json.loads(path.read_bytes())["fingerprint"])
        with np.load(path, allow_pickle=False) as data:
            return str(data["fingerprint"])
    except Exception:  # whatever a truncated or foreign file raises (EOFError, BadZipFile, ...)
        return None


def done_file(plan: Plan, task: Task) -> Path:
    """The output that carries the task's fingerprint, written after the others."""
    if task.kind == "bake":
        path = outputs(plan, task)[0]
        return path.with_suffix(".json") if task.shot.blend is not None else path
    return marker(plan, task)


def is_done(plan: Plan, task: Task) -> bool:
    if not all(f.is_file() for f in outputs(plan, task)):
        return False
    return stored_fingerprint(done_file(plan, task)) == fingerprint(task)


def _save_latents(path: Path, z: np.ndarray, v: np.ndarray, frame_rate: float, first: int, key: str) -> None:
    with replacing(path) as partial, open(partial, "wb") as f:  # a file object: NumPy adds no suffix
        np.savez(f, z=z, v=v, frame_rate=frame_rate, first_frame=first, fingerprint=key)


def _bake(plan: Plan, task: Task, threads: int) -> str:
    """The rollout over the task's frames in pieces of `checkpoint` steps, each piece starting
    from the state the last one reached (which continues the rollout exactly), saved after each."""
    shot, (first, last) = task.shot, task.frames
    dynamics = load_avatar(str(shot.avatar)).require_dynamics()
    features = dynamics.features(shot_motion(shot))[first:last + 1]
    folder, key = plan.folder(task), fingerprint(task)
    folder.mkdir(parents=True, exist_ok=True)
    checkpoint = folder / CHECKPOINT
    z = v = None
    note = ""
    if stored_fingerprint(checkpoint) == key:
        try:
            with np.load(checkpoint, allow_pickle=False) as data:
                z, v = np.asarray(data["z"], np.float32), np.asarray(data["v"], np.float32)
            if z.ndim != 2 or z.shape != v.shape or not 1 <= len(z) <= len(features) or not np.isfinite(z).all():
                raise ValueError("not a state of this bake")
            note = f"resumed the bake at frame {first + len(z) - 1}"
        except Exception:  # damaged: start again
            z = v = None
    step = plan.listing.checkpoint
    while z is None or len(z) < len(features):
        if z is None:
            piece = dynamics.rollout(features=features[:step], init=task.variant.init, threads=threads or 1,
                                     **shot.gains)
            z, v = piece.z, piece.v
        else:
            k = len(z) - 1  # the piece starts at the last state reached, which it repeats
            piece = dynamics.rollout(features=features[k:k + step + 1], init=z[k], velocity=v[k],
                                     threads=threads or 1, **shot.gains)
            z, v = np.concatenate([z, piece.z[1:]]), np.concatenate([v, piece.v[1:]])
        if len(z) < len(features):
            _save_latents(checkpoint, z, v, dynamics.frame_rate, first, key)
    _save_latents(folder / LATENTS, z, v, dynamics.frame_rate, first, key)
    checkpoint.unlink(missing_ok=True)
    return note


def _render(plan: Plan, task: Task, threads: int) -> None:
    from ..render_avatar import cameras_for, render_motion

    shot, (first, last) = task.shot, task.frames
    bake = plan.task(task.after[0])
    latents = plan.folder(task) / LATENTS
    if stored_fingerprint(latents) != fingerprint(bake):
        raise _core.DrapeError(f"its bake {bake.id} has not finished ({latents} is missing or stale)")
    avatar, motion = load_avatar(str(shot.avatar)), shot_motion(shot)
    with np.load(latents, allow_pickle=False) as data:
        z_baked, z_first = data["z"], int(data["first_frame"])
    z = np.zeros((motion.frames, z_baked.shape[1]), np.float32)  # indexed by frame, as render_motion reads it
    z[z_first:z_first + len(z_baked)] = z_baked
    views = cameras_for(shot.camera, motion, avatar.rig, *shot.resolution)
    files = render_motion(avatar, motion, z, views, plan.folder(task) / "frames", fmt=shot.format, samples=shot.samples,
                          threads=threads, frames=range(first, last + 1), progress=lambda line: None)
    with replacing(marker(plan, task)) as partial:
        partial.write_text(json.dumps({"fingerprint": fingerprint(task), "frames": [f.name for f in files]}))


def _animate(plan: Plan, task: Task) -> None:
    from ..render_avatar import write_animation

    chunks = [plan.task(i) for i in task.after]
    missing = [c.id for c in chunks if not is_done(plan, c)]
    if missing:
        raise _core.DrapeError(f"its render tasks have not finished: {', '.join(missing[:3])}")
    frames = [f for c in chunks for f in outputs(plan, c)[:-1]]
    avatar = load_avatar(str(task.shot.avatar))
    write_animation(frames, str(animation(plan, task)), avatar.require_dynamics().frame_rate,
                    trained=avatar.gaussian_model.trained)
    with replacing(marker(plan, task)) as partial:
        partial.write_text(json.dumps({"fingerprint": fingerprint(task), "frames": len(frames)}))
