"""`drape render`: the decoded avatar over a motion, without Blender. The motion is retargeted onto
the avatar's rig (unless it is on it already) and resampled to the model's rate; the latents
are rolled out by the avatar's dynamics (or read from a bake); each frame is decoded, skinned
and splatted by the core from a camera that follows the character (front, orbit) or stands
where a camera file puts it.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import _core
from .atomic import replacing
from .avatar import AvatarModel
from .motion import in_joint_order, joint_groups, read_bvh
from .rendering import write_image
from .scene_layer import render_layer

FRAMES_PER_CALL = 8  # frames decoded per call into the core: bounds the Gaussians held at once


@dataclass(frozen=True)
class View:
    K: np.ndarray
    world_to_camera: np.ndarray
    width: int
    height: int


def motion_on_rig(clip: _core.Motion, rig: _core.Rig, fps: float, groups=None) -> _core.Motion:
    """`clip` on the rig's skeleton at `fps`: reordered when it has the rig's joints, else
    retargeted through the 14 joint groups (as the add-on imports motion)."""
    clip = clip.resample(fps)
    if sorted(clip.joint_names) == sorted(rig.joint_names):
        return in_joint_order(clip, rig.joint_names)
    source, target = joint_groups(clip, groups), joint_groups(list(rig.joint_names))
    return _core.retarget(clip, source, rig, target, _core.match_joints(clip, source, rig, target))


def look_at(eye, target, width: int, height: int, focal: float) -> View:
    """An OpenCV camera at `eye` looking at `target`, rig-space Y up."""
    forward = np.asarray(target, float) - np.asarray(eye, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    R = np.stack([right, down, forward])
    w2c = np.eye(4)
    w2c[:3, :3], w2c[:3, 3] = R, -R @ np.asarray(eye, float)
    K = np.array([[focal, 0, width / 2], [0, focal, height / 2], [0, 0, 1.0]])
    return View(K, w2c, width, height)


def read_camera(path: str, width: int | None, height: int | None) -> View:
    """A camera file: one object with K (3x3, pixels), world_to_camera (4x4, OpenCV axes, rig
    space) and width, height; or a capture's cameras.json, whose first camera is taken."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as e:
        raise _core.DrapeError(f"{path}: cannot read the camera ({e})") from None
    if isinstance(data, dict) and isinstance(data.get("cameras"), list) and data["cameras"]:
        data = data["cameras"][0]
    try:
        K, w2c = np.array(data["K"], float), np.array(data["world_to_camera"], float)
        w, h = int(data["width"]), int(data["height"])
    except (KeyError, TypeError, ValueError) as e:
        raise _core.DrapeError(f"{path}: a camera needs K, world_to_camera, width and height ({e})") from None
    if K.shape != (3, 3) or w2c.shape != (4, 4) or not (np.isfinite(K).all() and np.isfinite(w2c).all()):
        raise _core.DrapeError(f"{path}: K must be a finite 3x3 and world_to_camera a finite 4x4 matrix")
    if width and height and (width, height) != (w, h):  # another resolution: scale the intrinsics
        K = K * np.array([[width / w], [height / h], [1.0]])
        w, h = width, height
    return View(K, w2c, w, h)


def cameras_for(spec: str, motion: _core.Motion, rig: _core.Rig, width: int | None, height: int | None) -> list:
    """One camera per frame (width, height None: 512 x 512, or the camera file's). front: facing the character's front (+Z), following its pelvis;
    orbit: the same distance, one turn around it over the clip; else a camera file."""
    if spec not in ("front", "orbit"):
        view = read_camera(spec, width, height)
        return [view] * motion.frames
    width, height = width or 512, height or 512
    _, positions = _core.posed_joints(rig, motion)
    root = positions[:, 0]
    low, high = positions[..., 1].min() - 0.1, positions[..., 1].max() + 0.3  # joints lie inside the body
    centre_y = 0.5 * (low + high)
    focal = 1.2 * max(width, height)
    distance = 1.1 * (high - low) * focal / height  # the character's height fits 90 % of the image
    views = []
    for f in range(motion.frames):
        target = np.array([root[f, 0], centre_y, root[f, 2]])
        angle = 2 * math.pi * f / max(1, motion.frames) if spec == "orbit" else 0.0
        eye = target + distance * np.array([math.sin(angle), 0.0, math.cos(angle)]) + [0, 0.15 * distance, 0]
        views.append(look_at(eye, target, width, height, focal))
    return views


def latents_for(avatar: AvatarModel, motion: _core.Motion, path: str | None, **gains) -> np.ndarray:
    """(frames, d_z): a bake's z (.npz with z, or .npy) or the dynamics' rollout over the motion."""
    latent_dim = avatar.decoder_latent_dim
    if path is None:
        return avatar.require_dynamics().rollout(motion, **gains).z
    try:
        data = np.load(path, allow_pickle=False)
        z = data["z"] if isinstance(data, np.lib.npyio.NpzFile) else data
    except (OSError, ValueError, KeyError) as e:
        raise _core.DrapeError(f"{path}: cannot read latents ({e}); expected a bake's .npz (z) or a .npy") from None
    z = np.asarray(z, np.float32)
    if z.ndim != 2 or z.shape[1] != latent_dim or not np.isfinite(z).all():
        raise _core.DrapeError(f"{path}: latents must be a finite (frames, {latent_dim}) array, got {z.shape}")
    if len(z) < motion.frames:
        raise _core.DrapeError(f"{path}: {len(z)} frames of latents for a motion of {motion.frames} frames")
    return np.ascontiguousarray(z[: motion.frames])


def render_motion(avatar: AvatarModel, motion: _core.Motion, z: np.ndarray, views: list, out: Path, fmt: str = "png",
                  samples: int = 1, threads: int = 0, frames: range | None = None, progress=print) -> list:
    """Renders the frames (default: every one) to out/frame_NNNN.png (or .exr), each file
    written whole or not at all, `samples` x `samples` rays per pixel
    (scene_layer.render_layer); z and views are indexed by frame. Returns the paths."""
    gaussians = avatar.require_gaussians()
    frames = range(motion.frames) if frames is None else frames
    out.mkdir(parents=True, exist_ok=True)
    paths, started = [], time.perf_counter()
    for first in range(frames.start, frames.stop, FRAMES_PER_CALL):
        count = min(FRAMES_PER_CALL, frames.stop - first)
        g = gaussians.posed(motion, z, threads=threads, first=first, count=count)
        for k in range(count):
            f = first + k
            frame = {name: g[name][k] for name in ("means", "rotations", "scales", "opacities", "sh")}
            image = render_layer(frame, views[f], samples=samples, threads=threads)
            path = out / f"frame_{f:04d}.{fmt}"
            with replacing(path) as partial:
                write_image(partial, image)
            paths.append(path)
        done = first + count - frames.start
        eta = (time.perf_counter() - started) / done * (len(frames) - done)
        progress(f"frame {done}/{len(frames)}, ETA {eta:.0f} s")
    return paths


def write_animation(frames: list, path: str, fps: float, trained: bool, background=(0.16, 0.16, 0.18)) -> None:
    """A GIF (Pillow) or an MP4 (ffmpeg, when installed) of the PNG frames over `background`;
    an untrained avatar's frames carry a label that says so."""
    from PIL import Image, ImageDraw

    ext = os.path.splitext(path)[1].lower()
    if ext not in (".gif", ".mp4"):
        raise _core.DrapeError(f"{path}: an animation is a .gif or an .mp4")
    if ext == ".mp4" and shutil.which("ffmpeg") is None:
        raise _core.DrapeError("writing .mp4 needs ffmpeg on the PATH (apt-get install ffmpeg); .gif needs nothing")
    images = []
    for p in frames:
        with Image.open(p) as im:
            rgba = im.convert("RGBA")
        canvas = Image.new("RGBA", rgba.size, tuple(int(255 * c) for c in background) + (255,))
        canvas.alpha_composite(rgba)
        if not trained:
            ImageDraw.Draw(canvas).text((6, 6), "UNTRAINED avatar", fill=(230, 80, 60, 255))
        images.append(canvas.convert("RGB"))
    if ext == ".gif":
        with replacing(path) as partial:
            images[0].save(partial, save_all=True, append_images=images[1:], duration=int(round(1000 / fps)), loop=0)
        return
    workdir = Path(path).with_suffix(".frames")
    workdir.mkdir(exist_ok=True)
    for i, im in enumerate(images):
        im.save(workdir / f"{i:05d}.png")
    with replacing(path) as partial:
        r = subprocess.run(["ffmpeg", "-y", "-loglevel", "error", "-framerate", f"{fps:g}", "-i",
                            str(workdir / "%05d.png"), "-pix_fmt", "yuv420p", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
                            str(partial)], capture_output=True, text=True)
        shutil.rmtree(workdir, ignore_errors=True)
        if r.returncode != 0:
            raise _core.DrapeError(f"ffmpeg failed: {r.stderr.strip()[-300:]}")


def render_command(args, progress=print) -> dict:
    from .avatar import load

    avatar = load(args.avatar)
    avatar.require_gaussians()
    width, height = args.resolution or (None, None)
    fps = avatar.dynamics.frame_rate if avatar.dynamics is not None else 30.0
    motion = motion_on_rig(read_bvh(args.motion), avatar.rig, fps, args.groups)
    z = latents_for(avatar, motion, args.latents, stiffness=args.stiffness, damping=args.damping,
                    pose_response=args.pose_response)
    views = cameras_for(args.camera, motion, avatar.rig, width, height)
    out = Path(args.out)
    paths = render_motion(avatar, motion, z, views, out, fmt=args.format, samples=args.samples, threads=args.threads,
                          progress=progress)
    if args.animation:
        if args.format != "png":
            raise _core.DrapeError("an animation is made from PNG frames: drop --format exr or --animation")
        write_animation(paths, args.animation, fps, avatar.gaussian_model.trained)
    return {"frames": len(paths), "out": str(out), "trained": avatar.gaussian_model.trained}
