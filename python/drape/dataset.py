"""Captures on disk (docs/dataset-format.md): cameras, per-camera images and masks, the rig's
poses, the simulated garment. Files from outside are checked before use."""
from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import _core


@dataclass(frozen=True)
class Camera:
    """A pinhole camera in OpenCV convention (x right, y down, z forward), world = Drape's rig
    space (Y up, metres), pixel centres at +0.5."""
    name: str
    frontal: bool
    width: int
    height: int
    K: np.ndarray                # (3, 3) pixels
    world_to_camera: np.ndarray  # (4, 4)
    held_out: bool = False       # for novel-view evaluation only: never train on it

    def project(self, points: np.ndarray) -> np.ndarray:
        """(n, 3) world points -> (n, 2) pixel coordinates and (n,) depths along z."""
        p = np.asarray(points, dtype=np.float64) @ self.world_to_camera[:3, :3].T + self.world_to_camera[:3, 3]
        uv = p @ self.K.T
        return uv[:, :2] / uv[:, 2:3], p[:, 2]


class Capture:
    def __init__(self, path: os.PathLike | str):
        self.path = Path(path)
        meta = self._json("meta.json")
        if meta.get("format") != "drape-capture" or meta.get("format_version") != 1:
            raise _core.DrapeError(f"{self.path / 'meta.json'}: not a Drape capture of format version 1")
        self.meta = meta
        self.frames = _int(meta, "frames", self.path / "meta.json")
        fps = meta.get("fps")
        if not isinstance(fps, (int, float)) or not 0 < fps < 10000:
            raise _core.DrapeError(f"{self.path / 'meta.json'}: 'fps' must be a positive number")
        self.fps = float(fps)
        cams = self._json("cameras.json").get("cameras")
        if not isinstance(cams, list) or not cams or not all(isinstance(c, dict) for c in cams):
            raise _core.DrapeError(f"{self.path / 'cameras.json'}: no cameras")
        self.cameras = [self._camera(c) for c in cams]
        if len({c.name for c in self.cameras}) != len(self.cameras):
            raise _core.DrapeError(f"{self.path / 'cameras.json'}: two cameras share a name")
        frontal = [c for c in self.cameras if c.frontal]
        if len(frontal) != 1:
            raise _core.DrapeError(f"{self.path / 'cameras.json'}: needs exactly one frontal camera")
        self.frontal = frontal[0]
        if self.frontal.held_out:
            raise _core.DrapeError(f"{self.path / 'cameras.json'}: the frontal camera cannot be held out "
                                   "(the default latents come from it)")
        self.training_cameras = [c for c in self.cameras if not c.held_out]
        self.held_out_cameras = [c for c in self.cameras if c.held_out]
        poses = self._npz("poses.npz")
        names = self._array(poses, "joint_names", "poses.npz", (-1,))
        if names.dtype.kind not in "US" or len(names) == 0:
            raise _core.DrapeError(f"{self.path / 'poses.npz'}: 'joint_names' must be a list of names")
        self.joint_names = [str(n) for n in names]
        J = len(self.joint_names)
        self._poses = {k: self._array(poses, k, "poses.npz", shape) for k, shape in (
            ("parents", (J,)), ("rotations", (self.frames, J, 4)), ("translations", (self.frames, J, 3)),
            ("offsets", (J, 3)), ("joint_positions", (self.frames, J, 3)))}
        frame_time = self._array(poses, "frame_time", "poses.npz", ())
        self.frame_time = float(frame_time)
        if not (self.frame_time > 0 and abs(self.frame_time * self.fps - 1) < 1e-6):
            raise _core.DrapeError(f"{self.path / 'poses.npz'}: frame_time {self.frame_time} disagrees with "
                                   f"meta.json's {self.fps} fps")
        garment = self._npz("garment.npz")
        self.garment_vertices = self._array(garment, "vertices", "garment.npz", (self.frames, -1, 3))
        self.garment_triangles = self._array(garment, "triangles", "garment.npz", (-1, 3))
        t = self.garment_triangles
        if t.dtype.kind not in "iu" or (t.size and (t.min() < 0 or t.max() >= self.garment_vertices.shape[1])):
            raise _core.DrapeError(f"{self.path / 'garment.npz'}: triangles must be vertex indices of the garment")

    @property
    def joint_positions(self) -> np.ndarray:
        """(frames, joints, 3) world positions of the rig's joints."""
        return self._poses["joint_positions"]

    @property
    def motion(self) -> _core.Motion:
        """The rig's pose per frame, world-aligned (as pose features read it)."""
        p = self._poses
        return _core.Motion(self.joint_names, p["parents"].astype(np.int32), p["offsets"], p["rotations"],
                            p["translations"], self.frame_time)

    def camera(self, name: str) -> Camera:
        for c in self.cameras:
            if c.name == name:
                return c
        raise _core.DrapeError(f"{self.path}: no camera '{name}' (cameras: {', '.join(c.name for c in self.cameras)})")

    def image(self, camera: Camera | str, frame: int) -> np.ndarray:
        """(height, width, 3) uint8 RGB, the background black."""
        return self._png("images", camera, frame, "RGB")

    def mask(self, camera: Camera | str, frame: int) -> np.ndarray:
        """(height, width) bool: the character and its garment."""
        return self._png("masks", camera, frame, "L") >= 128

    def _png(self, folder, camera, frame, mode):
        from PIL import Image
        cam = camera if isinstance(camera, Camera) else self.camera(camera)
        if not 0 <= frame < self.frames:
            raise _core.DrapeError(f"{self.path}: frame {frame} is outside 0..{self.frames - 1}")
        path = self.path / folder / cam.name / f"{frame:06d}.png"
        try:
            with Image.open(path) as im:
                if im.size != (cam.width, cam.height):
                    raise _core.DrapeError(f"{path}: {im.size[0]}x{im.size[1]}, the camera says {cam.width}x{cam.height}")
                return np.asarray(im.convert(mode))
        except (OSError, SyntaxError) as e:
            raise _core.DrapeError(f"{path}: cannot read the image ({e})") from None

    def _json(self, name):
        path = self.path / name
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            hint = " (an incomplete capture: meta.json is written last)" if name == "meta.json" else ""
            raise _core.DrapeError(f"{path}: no such file{hint}") from None
        except (OSError, ValueError) as e:
            raise _core.DrapeError(f"{path}: cannot read ({e})") from None
        if not isinstance(data, dict):
            raise _core.DrapeError(f"{path}: expected a JSON object")
        return data

    def _npz(self, name):
        import zipfile
        try:
            return dict(np.load(self.path / name, allow_pickle=False))
        except FileNotFoundError:
            raise _core.DrapeError(f"{self.path / name}: no such file") from None
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
            raise _core.DrapeError(f"{self.path / name}: cannot read ({e})") from None

    def _array(self, data, key, file, shape):
        if key not in data:
            raise _core.DrapeError(f"{self.path / file}: has no '{key}'")
        a = data[key]
        if a.ndim != len(shape) or any(s >= 0 and d != s for d, s in zip(a.shape, shape)):
            raise _core.DrapeError(f"{self.path / file}: '{key}' has shape {a.shape}, expected {shape}")
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            raise _core.DrapeError(f"{self.path / file}: '{key}' holds non-finite values")
        return a

    def _camera(self, c) -> Camera:
        where = self.path / "cameras.json"
        try:
            K = np.array(c["K"], dtype=np.float64)
            w2c = np.array(c["world_to_camera"], dtype=np.float64)
            cam = Camera(str(c["name"]), c.get("frontal", False), int(c["width"]), int(c["height"]), K, w2c,
                         c.get("held_out", False))
        except (KeyError, TypeError, ValueError) as e:
            raise _core.DrapeError(f"{where}: a camera entry is malformed ({e})") from None
        if not isinstance(cam.held_out, bool):
            raise _core.DrapeError(f"{where}: camera '{cam.name}': 'held_out' must be true or false, "
                                   f"not {json.dumps(cam.held_out)}")
        # Names become folder names: nothing that could climb out of the capture.
        if not re.fullmatch(r"[A-Za-z0-9_-]{1,64}", cam.name) or not isinstance(cam.frontal, bool):
            raise _core.DrapeError(f"{where}: camera names are letters, digits, _ and -, and 'frontal' is true or false")
        if K.shape != (3, 3) or w2c.shape != (4, 4) or not (np.isfinite(K).all() and np.isfinite(w2c).all()):
            raise _core.DrapeError(f"{where}: camera '{cam.name}' needs a finite 3x3 K and 4x4 world_to_camera")
        if not (0 < cam.width <= 16384 and 0 < cam.height <= 16384):
            raise _core.DrapeError(f"{where}: camera '{cam.name}' has an absurd image size")
        return cam


def _int(d, key, where):
    v = d.get(key)
    if not isinstance(v, int) or v < 1:
        raise _core.DrapeError(f"{where}: '{key}' must be a positive integer")
    return v


def load_capture(path: os.PathLike | str) -> Capture:
    """Opens a capture written by `python3 -m drape capture` (raises DrapeError naming the
    file and what is wrong)."""
    return Capture(path)
