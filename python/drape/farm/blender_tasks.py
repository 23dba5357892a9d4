"""The tasks of a .blend shot, run by Blender with the add-on (blender_script.py inside it): the
bake saves baked.blend beside a baked.json that carries its fingerprint; render tasks open
baked.blend and render their frames. Each worker's Blender is the command in DRAPE_BLENDER
(default `blender -b`), with the add-on module DRAPE_BLENDER_ADDON (default drape_blender;
bl_ext.user_default.drape_blender for an extension install): a worker's setting, not the shot
list's, so a shot list never names a program to run."""
from __future__ import annotations

import json
import os
import shlex
import subprocess
from pathlib import Path

from .. import _core
from ..atomic import replacing
from .plan import Plan, Task, fingerprint

SCRIPT = Path(__file__).with_name("blender_script.py")


def run(plan: Plan, task: Task) -> str:
    """Runs a .blend shot's task; returns a note for its result ("" or where a bake resumed)."""
    from .tasks import is_done, marker, outputs, stored_fingerprint

    shot, folder = task.shot, plan.folder(task)
    folder.mkdir(parents=True, exist_ok=True)
    baked = folder / "baked.blend"
    common = {"kind": task.kind, "avatar_object": shot.avatar_object}
    if task.kind == "bake":
        key = fingerprint(task)
        checkpoint = folder / "baked.checkpoint.blend"
        resume = checkpoint.is_file() and stored_fingerprint(checkpoint.with_suffix(".json")) == key
        log = _blender(plan, checkpoint if resume else shot.blend, {
            **common, "frames": list(task.frames), "init": task.variant.init, **shot.gains, "save": str(baked),
            "checkpoint": plan.listing.checkpoint, "checkpoint_blend": str(checkpoint),
            "checkpoint_json": str(checkpoint.with_suffix(".json")), "fingerprint": key, "resume": resume})
        with replacing(baked.with_suffix(".json")) as partial:
            partial.write_text(json.dumps({"fingerprint": key}))
        checkpoint.with_suffix(".json").unlink(missing_ok=True)
        checkpoint.unlink(missing_ok=True)
        resumed = [line for line in log.splitlines() if line.startswith("drape: resumed the bake at frame ")]
        return resumed[0][len("drape: "):] if resumed else ""
    bake = plan.task(task.after[0])
    if not is_done(plan, bake):
        raise _core.DrapeError(f"its bake {bake.id} has not finished ({baked} is missing or stale)")
    frames = outputs(plan, task)[:-1]
    frames[0].parent.mkdir(parents=True, exist_ok=True)
    _blender(plan, baked, {**common, "format": shot.format,
                           "frames": [[f, str(p)] for f, p in zip(range(task.frames[0], task.frames[1] + 1), frames)]})
    with replacing(marker(plan, task)) as partial:
        partial.write_text(json.dumps({"fingerprint": fingerprint(task), "frames": [p.name for p in frames]}))
    return ""


def _blender(plan: Plan, blend: Path, args: dict) -> str:
    """Runs the script in Blender on `blend`; returns Blender's output."""
    blender = shlex.split(os.environ.get("DRAPE_BLENDER", "blender -b"), posix=os.name != "nt")
    command = [*blender, str(blend), "--addons", os.environ.get("DRAPE_BLENDER_ADDON", "drape_blender"),
               "--python-exit-code", "1", "--python", str(SCRIPT), "--", json.dumps(args)]
    r = subprocess.run(command, capture_output=True, text=True)
    if r.returncode != 0:
        raise _core.DrapeError(f"Blender failed (exit code {r.returncode}): {_reason(r.stdout + r.stderr)}")
    return r.stdout


def _reason(log: str) -> str:
    """The line of Blender's log that says why a script failed: the error its exception raised."""
    raised = [line for line in log.splitlines() if line.startswith("RuntimeError: ")]
    if not raised:
        return log.strip()[-300:] or "no output"
    reason = raised[-1][len("RuntimeError: "):]
    while reason.startswith("Error: "):  # each operator layer adds one
        reason = reason[len("Error: "):]
    return reason.strip()
