"""Runs the studio (scene.py) in a fresh Blender process (the bpy module) and reports progress;
writes meta.json last, so a dataset without it is incomplete."""
from __future__ import annotations

import datetime
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from .. import _core, motion_library, procedural
from ..atomic import replacing
from ..motion import write_bvh
from .presets import CaptureSettings

ROOT = Path(__file__).resolve().parents[3]
ADDON_ZIP = ROOT / "build" / "drape-blender.zip"
DEFAULT_CHARACTER = ROOT / "examples" / "drape-example.glb"


def capture(out: str | os.PathLike, settings: CaptureSettings, motion: str = "spin_stop",
            character: str | os.PathLike | None = None, progress=print) -> dict:
    """Writes a capture of `character` (an avatar file, or any rigged glTF; default Drape's own
    character) performing `motion` (a procedural motion name or a BVH path) to `out`."""
    out = Path(out)
    if (out / "meta.json").exists() or (out.exists() and any(out.iterdir())):
        raise _core.DrapeError(f"{out}: exists and is not empty; captures are never written over")
    if not ADDON_ZIP.exists():
        raise _core.DrapeError(f"{ADDON_ZIP} is missing; `make build` makes it")
    character = Path(character) if character else DEFAULT_CHARACTER
    if not character.exists():
        raise _core.DrapeError(f"{character}: no such file")
    kind = "avatar" if _is_avatar(character) else "rig"
    out.mkdir(parents=True, exist_ok=True)
    if motion in procedural.MOTIONS or motion in motion_library.LIBRARY:
        motion_path = out / f"{motion}.bvh"
        make = procedural.make if motion in procedural.MOTIONS else motion_library.make
        write_bvh(motion_path, make(motion, fps=30.0))
    else:
        motion_path = Path(motion)
        if not motion_path.exists():
            raise _core.DrapeError(f"{motion}: neither a procedural motion ({', '.join(procedural.MOTIONS)}), "
                                   f"nor one of the library's ({', '.join(motion_library.LIBRARY)}), nor a file")
    args = {"zip": str(ADDON_ZIP), "character": str(character), "kind": kind, "motion": str(motion_path),
            "settings": settings.to_dict(), "held_out": settings.held_out_cameras(), "out": str(out)}
    started = time.perf_counter()
    proc = subprocess.Popen([sys.executable, str(Path(__file__).with_name("scene.py")), "--", json.dumps(args)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    tail, done = [], None
    for line in proc.stdout:
        tail = (tail + [line])[-40:]
        if line.startswith("DRAPE-PROGRESS "):
            k, n = map(int, line.split()[1:3])
            progress(f"frame {k}/{n} ({time.perf_counter() - started:.0f} s)")
        elif line.startswith("DRAPE-DONE "):
            done = json.loads(line[len("DRAPE-DONE "):])
    if proc.wait() != 0 or done is None:
        raise _core.DrapeError("the studio failed in Blender:\n" + "".join(tail))
    meta = {"format": "drape-capture", "format_version": 1, "settings": settings.to_dict(),
            "character": str(character), "character_kind": kind, "motion": motion, "motion_file": str(motion_path),
            "frames": done["frames"], "cameras": done["cameras"], "fps": 30.0,
            "frontal_coverage": done["frontal_coverage"], "framing": done["framing"],
            "seconds_to_make": round(time.perf_counter() - started, 1), "drape_version": _core.__version__,
            "created": datetime.datetime.now(datetime.timezone.utc).replace(microsecond=0).isoformat()}
    if done["frontal_coverage"] < 1.0:
        progress(f"warning: the frontal camera sees the character's root in only {done['frontal_coverage']:.0%} "
                 "of the frames; latents from the others are empty")
    with replacing(out / "meta.json") as partial:  # written last, and whole: its presence means complete
        partial.write_text(json.dumps(meta, indent=1))
    return meta


def _is_avatar(path: Path) -> bool:
    try:
        _core.read_avatar(str(path))
        return True
    except _core.DrapeError as e:
        if "not a Drape avatar" in str(e):
            return False
        raise
