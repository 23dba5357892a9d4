"""`make demo`: roll the example model out over Drape's default motion, save and plot the latents."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import procedural
from .avatar import load
from .example_model import make_example_model
from .motion import read_bvh, write_bvh

ROOT = Path(__file__).resolve().parents[2]
UNTRAINED_MODEL = ROOT / "examples" / "drape-example.glb"
TRAINED_MODEL = ROOT / "examples" / "drape-trained.glb"  # committed; `make example-trained` remakes it
AVATAR = ROOT / "examples" / "drape-avatar.glb"  # committed; `make example-avatar` remakes it
ADDON_ZIP = ROOT / "build" / "drape-blender.zip"


def run_demo(out_dir: str, model_path: str | None = None, stiffness: float = 1.0, damping: float = 1.0,
             pose_response: float = 1.0) -> dict:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if model_path is None:  # the trained example when it has been made, else the untrained one
        default = TRAINED_MODEL if TRAINED_MODEL.exists() else UNTRAINED_MODEL
        model_path = str(default)
        if not default.exists():
            make_example_model(default)
    model = load(model_path)
    model.require_dynamics()

    # The motion goes through a BVH file so the demo exercises the same path as user clips.
    motion_path = out / "walk_turn_stop.bvh"
    write_bvh(motion_path, procedural.walk_turn_stop(fps=model.dynamics.frame_rate))
    motion = read_bvh(motion_path)
    result = model.dynamics.rollout(motion, stiffness=stiffness, damping=damping,
                                    pose_response=pose_response)
    distance = np.linalg.norm(result.z - model.dynamics.z_ref, axis=1)
    latents_path = out / "latents.npz"
    np.savez(latents_path, z=result.z, v=result.v, distance_to_ref=distance, frame_rate=result.frame_rate,
             trained=model.trained)
    plot_path = out / "latents.png"
    _plot(plot_path, result, distance, model.trained, os.path.basename(model_path))
    status = "trained" if model.trained else "UNTRAINED"
    print(f"{status} model {model_path}")
    print(f"motion  {motion_path} ({motion.frames} frames at {motion.fps:g} fps)")
    print(f"latents {latents_path}: z {result.z.shape}, max |z - z_ref| {distance.max():.3f}, final {distance[-1]:.4f}")
    print(f"plot    {plot_path}")
    outputs = {"latents": str(latents_path), "plot": str(plot_path), "motion": str(motion_path)}
    if AVATAR.exists():
        outputs.update(render_avatar_walk(out, motion_path))
    else:
        print(f"avatar   skipped: {AVATAR} is missing (make example-avatar makes it)")
    if AVATAR.exists():
        outputs.update(_blender_scene(out, motion_path,
                                      {"stiffness": stiffness, "damping": damping, "pose_response": pose_response}))
    return outputs


def render_avatar_walk(out: Path, motion_path: Path, size: int = 320) -> dict:
    """The shipped Gaussian avatar walking the same motion, its latents rolled out by its own
    dynamics: frames, a GIF and a strip of frames."""
    from types import SimpleNamespace

    from .render_avatar import render_command, write_animation

    frames = out / "avatar-frames"
    gif = out / "avatar-walk.gif"
    args = SimpleNamespace(avatar=str(AVATAR), motion=str(motion_path), out=str(frames), camera="front",
                           resolution=(size, size), format="png", animation=None, latents=None, groups=None, samples=1,
                           threads=0, stiffness=1.0, damping=1.0, pose_response=1.0)
    result = render_command(args, progress=lambda line: print(f"\rrender   {line}", end="", flush=True))
    print()
    paths = sorted(frames.glob("frame_*.png"))
    write_animation(paths[::2], str(gif), 15.0, result["trained"])  # every other frame keeps the GIF small
    strip = out / "avatar-strip.png"
    _avatar_strip(strip, paths, result["trained"])
    print(f"avatar   {frames} ({len(paths)} frames), {gif}, {strip}")
    return {"avatar_frames": str(frames), "avatar_gif": str(gif), "avatar_strip": str(strip)}


def _avatar_strip(path: Path, frames: list, trained: bool, count: int = 6) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    picks = np.linspace(0, len(frames) - 1, count).round().astype(int)
    fig, axes = plt.subplots(1, count, figsize=(2.0 * count, 2.4), facecolor=(0.16, 0.16, 0.18))
    for ax, k in zip(axes, picks):
        with Image.open(frames[k]) as im:
            ax.imshow(np.asarray(im.convert("RGBA")))
        ax.set_facecolor((0.16, 0.16, 0.18))
        ax.set_title(f"frame {k}", color="white", fontsize=8)
        ax.axis("off")
    title = "Drape's Gaussian avatar walking, its skirt driven by the latent dynamics"
    fig.suptitle(title if trained else title + " (UNTRAINED avatar)", color="white" if trained else "tomato", fontsize=9)
    fig.savefig(path, dpi=100, facecolor=fig.get_facecolor())
    plt.close(fig)


def _blender_scene(out: Path, motion_path: Path, gains: dict) -> dict:
    """The shipped avatar walking the same motion in a small Blender set, through the add-on in
    background Blender (examples/demo_scene.py): frames, a GIF and a strip, and the baked .blend."""
    import json
    import os
    import shutil
    import subprocess
    import sys
    import tempfile

    from .render_avatar import write_animation

    if not ADDON_ZIP.exists():
        print(f"blender  skipped: {ADDON_ZIP} is missing (make build makes it)")
        return {}
    script = ROOT / "examples" / "demo_scene.py"
    debian_blender = shutil.which("blender")

    def scene_in(command: list, **flags) -> dict:
        args = json.dumps({"zip": str(ADDON_ZIP), "avatar": str(AVATAR), "motion": str(motion_path), "out": str(out),
                           "gains": gains, **flags})
        with tempfile.TemporaryDirectory(prefix="drape-demo-profile-") as profile:  # the user's Blender untouched
            env = dict(os.environ)
            for name, sub in (("BLENDER_USER_SCRIPTS", "scripts"), ("BLENDER_USER_CONFIG", "config")):
                env[name] = os.path.join(profile, sub)
                os.makedirs(env[name])  # Blender 3.4 falls back to ~/.config for a folder that does not exist
            r = subprocess.run([*command, str(script), "--", args], capture_output=True, text=True, timeout=1200,
                               env=env)
        lines = [l for l in r.stdout.splitlines() if l.startswith("{")]
        if r.returncode != 0 or not lines:
            raise RuntimeError(f"the Blender demo scene failed:\n{(r.stdout + r.stderr)[-3000:]}")
        return json.loads(lines[-1])

    shot = scene_in([sys.executable], save=debian_blender is None)
    if debian_blender:
        shot["blend"] = scene_in([debian_blender, "-b", "--factory-startup", "--python-exit-code", "1", "--python"],
                                 render=False)["blend"]
    paths = [Path(shot["frames_dir"]) / f"frame_{f:04d}.png" for f in shot["frames"]]
    gif = out / "blender-shot.gif"
    write_animation(paths, str(gif), shot["fps"], shot["trained"])
    strip = out / "blender-shot.png"
    _shot_strip(strip, paths, shot["trained"])
    opens = "Blender 3.4 and later" if debian_blender else "Blender 5.0 and later"
    print(f"blender  {shot['blend']} (baked and set up for rendering; opens in {opens}, with the add-on)")
    print(f"shot     {shot['frames_dir']} ({len(paths)} frames), {gif}, {strip}")
    return {"blend": shot["blend"], "shot_gif": str(gif), "shot_strip": str(strip)}


def _shot_strip(path: Path, frames: list, trained: bool, count: int = 4) -> None:
    from PIL import Image, ImageDraw

    picks = [frames[k] for k in np.linspace(0, len(frames) - 1, count).round().astype(int)]
    images = [Image.open(p).convert("RGB") for p in picks]
    w, h = images[0].size
    strip = Image.new("RGB", (w * count, h + 22), (255, 255, 255))
    draw = ImageDraw.Draw(strip)
    title = "Drape's Gaussian avatar in a Blender scene: behind the pillar, its shadow on the floor"
    draw.text((6, 5), title if trained else title + " (UNTRAINED avatar)", fill=(0, 0, 0) if trained else (200, 40, 30))
    for k, (p, im) in enumerate(zip(picks, images)):
        strip.paste(im, (k * w, 22))
        draw.text((k * w + 6, 26), p.stem.replace("_", " "), fill=(255, 255, 255))
        im.close()
    strip.save(path)


def _plot(path: Path, result, distance: np.ndarray, trained: bool, model_name: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(result.z.shape[0]) / result.frame_rate
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6), sharex=True, constrained_layout=True)
    dims = np.argsort(-np.ptp(result.z, axis=0))[:5]  # the dimensions that move most
    for d in dims:
        top.plot(t, result.z[:, d], lw=1.2, label=f"z[{d}]")
    top.set_ylabel("latent value")
    top.legend(loc="upper right", ncol=5, fontsize=8)
    bottom.plot(t, distance, color="black", lw=1.5)
    bottom.set_ylabel("‖z − z_ref‖")
    bottom.set_xlabel("time (s)")
    phases = procedural.PHASES["walk_turn_stop"]
    for ax in (top, bottom):
        for i, (start, end, _) in enumerate(phases):
            ax.axvspan(start, end, color=f"C{i}", alpha=0.08)
        ax.grid(alpha=0.3)
    for i, (start, _, label) in enumerate(phases):  # at each phase's start, staggered: phases overlap
        bottom.text(start + 0.1, 0.05 + 0.09 * (i % 2), label, transform=bottom.get_xaxis_transform(), ha="left",
                    va="bottom", fontsize=8)
    title = f"Latent rollout of {model_name} over walk, turn, stop, turn back"
    if not trained:
        title += "\nUNTRAINED MODEL: random force networks, the motion is not learned"
    fig.suptitle(title, color="black" if trained else "firebrick")
    fig.savefig(path, dpi=110)
    plt.close(fig)
