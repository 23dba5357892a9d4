"""The shot list of a batch: TOML or JSON, each shot validated on its own, so that a broken
entry fails alone with its message and the others still run (docs/farm.md has the format)."""
from __future__ import annotations

import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .. import _core

NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,47}")  # a folder name and an OpenJD step name
INIT = re.compile(r"rest|bank:[0-9]+|seed:[0-9]+")
TOP_KEYS = {"out", "chunk", "checkpoint", "defaults", "shots"}
SHOT_KEYS = {"name", "avatar", "motion", "blend", "avatar_object", "frames", "stiffness", "damping",
             "pose_response", "init", "seeds", "render", "animation", "camera", "resolution", "samples", "format",
             "groups"}
MAX_SEEDS = 1000


@dataclass(frozen=True)
class Variant:
    """One bake of a shot: its initial state and the folder its outputs go to."""
    name: str   # "rest", "bank3", "seed0"
    init: str   # as `drape bake --init` takes it


@dataclass(frozen=True)
class Shot:
    name: str
    avatar: Path | None = None
    motion: Path | None = None
    blend: Path | None = None
    avatar_object: str = ""
    frames: tuple[int, int] | None = None   # first and last, inclusive
    stiffness: float = 1.0
    damping: float = 1.0
    pose_response: float = 1.0
    variants: tuple[Variant, ...] = (Variant("rest", "rest"),)
    render: bool = True
    animation: str = ""   # "gif" or "mp4": one more task makes it from the frames
    camera: str = "front"
    resolution: tuple[int, int] = (512, 512)
    samples: int = 1
    format: str = "png"
    groups: str | None = None

    @property
    def gains(self) -> dict:
        return {"stiffness": self.stiffness, "damping": self.damping, "pose_response": self.pose_response}


@dataclass
class ShotList:
    path: Path
    out: Path
    chunk: int        # frames per render task
    checkpoint: int   # bake steps between saved states
    shots: list[Shot]
    errors: dict[str, str] = field(default_factory=dict)  # shot label -> why it cannot run


def read(path) -> dict:
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as e:
        raise _core.DrapeError(f"{path}: cannot read the shot list ({e.strerror or e})") from None
    except UnicodeDecodeError as e:
        raise _core.DrapeError(f"{path}: the shot list is not UTF-8 text ({e.reason} at byte {e.start})") from None
    try:
        if path.suffix.lower() == ".json":
            data = json.loads(text)
        elif path.suffix.lower() == ".toml":
            data = tomllib.loads(text)
        else:
            raise _core.DrapeError(f"{path}: a shot list is a .toml or a .json file")
    except (ValueError, tomllib.TOMLDecodeError) as e:
        raise _core.DrapeError(f"{path}: not valid {path.suffix[1:].upper()}: {e}") from None
    if not isinstance(data, dict):
        raise _core.DrapeError(f"{path}: the shot list must be a table (object) with a 'shots' list")
    return data


def load(path) -> ShotList:
    """Reads and validates a shot list. Errors of the list itself raise DrapeError; a bad shot
    lands in `errors` under its name (or #N) and the rest load."""
    path = Path(path).resolve()
    data = read(path)
    unknown = set(data) - TOP_KEYS
    if unknown:
        raise _core.DrapeError(f"{path}: unknown key(s) {', '.join(sorted(unknown))} (known: {', '.join(sorted(TOP_KEYS))})")
    shots = data.get("shots")
    if not isinstance(shots, list) or not shots:
        raise _core.DrapeError(f"{path}: no shots: give a non-empty list 'shots' ([[shots]] tables in TOML)")
    defaults = data.get("defaults", {})
    if not isinstance(defaults, dict) or set(defaults) & {"name"}:
        raise _core.DrapeError(f"{path}: 'defaults' must be a table of shot keys other than name")
    out = data.get("out", f"{path.stem}-out")
    if not isinstance(out, str) or not out:
        raise _core.DrapeError(f"{path}: 'out' must be a folder path")
    listing = ShotList(path, (path.parent / out).resolve(), _positive(data, "chunk", 10, path),
                       _positive(data, "checkpoint", 100, path), [])
    seen = set()  # names in lower case: folders of names that differ in case alone collide on some systems
    for k, entry in enumerate(shots, 1):
        label = entry.get("name") if isinstance(entry, dict) and isinstance(entry.get("name"), str) else f"#{k}"
        try:
            if not isinstance(entry, dict):
                raise ValueError("a shot must be a table (object)")
            shot = _shot({**defaults, **entry}, path.parent, own=set(entry))
            if shot.name.lower() in seen:
                raise ValueError(f"the name '{shot.name}' is used by an earlier shot (names are compared ignoring case)")
            seen.add(shot.name.lower())
            listing.shots.append(shot)
        except ValueError as e:
            if label in listing.errors or label.lower() in seen:
                label = f"{label} (#{k})"
            listing.errors[label] = str(e)
    return listing


def _positive(data, key, default, path) -> int:
    value = data.get(key, default)
    if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= 1_000_000:
        raise _core.DrapeError(f"{path}: '{key}' must be a whole number from 1 to 1000000, got {value!r}")
    return value


AVATAR_SHOT_KEYS = ("motion", "camera", "resolution", "samples", "groups", "animation")


def _shot(entry: dict, base: Path, own: set) -> Shot:
    """A Shot from one entry with the defaults merged in (`own`: the keys the entry itself
    gives); ValueError names what is wrong."""
    unknown = set(entry) - SHOT_KEYS
    if unknown:
        raise ValueError(f"unknown key(s) {', '.join(sorted(unknown))}")
    name = entry.get("name")
    if not isinstance(name, str) or not NAME.fullmatch(name):
        raise ValueError(f"name must be 1-48 letters, digits, '_', '.' or '-' (starting with a letter or digit), "
                         f"got {name!r}")
    kw = {"name": name}
    if "blend" in entry:
        if "avatar" in own or "motion" in own:
            raise ValueError("give either blend (a saved shot) or avatar and motion, not both")
        ignored = sorted(k for k in AVATAR_SHOT_KEYS if k in own)
        if ignored:
            raise ValueError(f"{', '.join(ignored)}: not for a .blend shot, which renders through its scene's camera "
                             "and settings")
        entry = {k: v for k, v in entry.items() if k not in AVATAR_SHOT_KEYS + ("avatar",)}  # defaults for avatar shots
        kw["blend"] = _file(entry, "blend", base, (".blend",))
        kw["avatar_object"] = _string(entry, "avatar_object", "")
        if "frames" not in entry:
            raise ValueError("a .blend shot needs frames = [first, last] (scene frames)")
    else:
        if "avatar" not in entry or "motion" not in entry:
            raise ValueError("a shot needs avatar and motion (files), or blend")
        kw["avatar"] = _file(entry, "avatar", base, (".glb",))
        kw["motion"] = _file(entry, "motion", base, (".bvh",))
    if "frames" in entry:
        frames = entry["frames"]
        if not (isinstance(frames, list) and len(frames) == 2 and all(_whole(f) for f in frames)
                and 0 <= frames[0] <= frames[1] <= 10_000_000):
            raise ValueError(f"frames must be [first, last] with 0 <= first <= last, got {frames!r}")
        kw["frames"] = (frames[0], frames[1])
    for gain in ("stiffness", "damping", "pose_response"):
        if gain in entry:
            value = entry[gain]
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
                    and value >= 0):
                raise ValueError(f"{gain} must be a finite number >= 0, got {value!r}")
            kw[gain] = float(value)
    kw["variants"] = _variants(entry)
    if "render" in entry:
        if not isinstance(entry["render"], bool):
            raise ValueError(f"render must be true or false, got {entry['render']!r}")
        kw["render"] = entry["render"]
    kw["format"] = _string(entry, "format", "png")
    if kw["format"] not in ("png", "exr"):
        raise ValueError(f"format must be png or exr, got {kw['format']!r}")
    kw["animation"] = _string(entry, "animation", "")
    if kw["animation"] not in ("", "gif", "mp4"):
        raise ValueError(f"animation must be gif or mp4, got {kw['animation']!r}")
    if kw["animation"] and not kw.get("render", True):
        raise ValueError("an animation is made of the rendered frames: it needs render = true")
    if kw["animation"] and "blend" in kw:
        raise ValueError("animation is for avatar shots: a .blend's movie is Blender's own output")
    if kw["animation"] and kw["format"] != "png":
        raise ValueError("an animation is made of PNG frames: drop format = exr or the animation")
    camera = _string(entry, "camera", "front")
    kw["camera"] = camera if camera in ("front", "orbit") else str(_file(entry, "camera", base, (".json",)))
    if "resolution" in entry:
        r = entry["resolution"]
        if not (isinstance(r, list) and len(r) == 2 and all(_whole(v) and 8 <= v <= 16384 for v in r)):
            raise ValueError(f"resolution must be [width, height], 8-16384 pixels each, got {r!r}")
        kw["resolution"] = (r[0], r[1])
    if "samples" in entry:
        if not (_whole(entry["samples"]) and 1 <= entry["samples"] <= 4):
            raise ValueError(f"samples must be 1-4 (rays per pixel side), got {entry['samples']!r}")
        kw["samples"] = entry["samples"]
    if "groups" in entry:  # a preset's name, or a JSON file beside the list
        groups = _string(entry, "groups", "")
        kw["groups"] = str(_file(entry, "groups", base, (".json",))) if groups.lower().endswith(".json") else groups
    return Shot(**kw)


def _variants(entry) -> tuple[Variant, ...]:
    if "seeds" in entry and "init" in entry:
        raise ValueError("give init (one initial state) or seeds (one bake per seed), not both")
    if "seeds" in entry:
        seeds = entry["seeds"]
        if _whole(seeds) and 1 <= seeds <= MAX_SEEDS:
            seeds = list(range(seeds))
        if not (isinstance(seeds, list) and seeds and len(seeds) <= MAX_SEEDS and all(_whole(s) and s >= 0 for s in seeds)
                and len(set(seeds)) == len(seeds)):
            raise ValueError(f"seeds must be a count K (1-{MAX_SEEDS}) or a list of distinct whole numbers >= 0, "
                             f"got {seeds!r}")
        return tuple(Variant(f"seed{s}", f"seed:{s}") for s in seeds)
    init = _string(entry, "init", "rest")
    if not INIT.fullmatch(init):
        raise ValueError(f"init must be rest, bank:N or seed:N, got {init!r}")
    return (Variant(init.replace(":", ""), init),)


def _whole(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _string(entry, key, default) -> str:
    value = entry.get(key, default)
    if not isinstance(value, str):
        raise ValueError(f"{key} must be a string, got {value!r}")
    return value


def _file(entry, key, base: Path, suffixes) -> Path:
    value = _string(entry, key, "")
    path = (base / value).resolve()
    if path.suffix.lower() not in suffixes:
        raise ValueError(f"{key} {value!r}: expected a {' or '.join(suffixes)} file")
    if not path.is_file():
        raise ValueError(f"{key} {value!r}: no such file ({path})")
    return path
