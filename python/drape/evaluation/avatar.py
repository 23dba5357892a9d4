"""`drape evaluate-avatar`: how well the trained avatar reproduces captures it did not train on.

For every capture and camera group (held-out cameras, never trained on; training cameras),
PSNR and SSIM over the character's mask, over the garment's region (the simulated skirt's
triangles projected into the camera) and over the rest of the mask (the body), for the avatar's
decoder driven by
  (i)   the latents extracted from the capture (its extractor's, the upper bound),
  (ii)  the latents its dynamics model rolls out from the pose alone,
  (iii) the static rest latent z_ref,
and (iv) the same decoder architecture trained without a latent (`train-avatar --pose-only`,
the paper's baseline), each from the same poses and cameras.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from .. import _core, latents
from ..avatar import AvatarModel, load
from ..dataset import load_capture
from ..motion import in_joint_order
from ..rendering import render_gaussians

EXTRACTED, ROLLOUT, STATIC, POSE_ONLY = ("(i) extracted z", "(ii) dynamics rollout", "(iii) static z_ref",
                                         "(iv) pose-only decoder")
METHODS = (EXTRACTED, ROLLOUT, STATIC, POSE_ONLY)
NAMES = ("means", "rotations", "scales", "opacities", "sh")


def garment_mask(capture, camera, frame: int) -> np.ndarray:
    """(H, W) bool: the pixels the simulated garment's triangles cover in the camera."""
    from PIL import Image, ImageDraw

    uv, depth = camera.project(capture.garment_vertices[frame])
    canvas = Image.new("L", (camera.width, camera.height), 0)
    draw = ImageDraw.Draw(canvas)
    for tri in capture.garment_triangles:
        if np.all(depth[tri] > 0):
            draw.polygon([tuple(p) for p in uv[tri]], fill=255)
    return np.asarray(canvas) > 0


def ssim_map(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-pixel SSIM (11 x 11 Gaussian window, sigma 1.5) of (H, W, 3) images in [0, 1],
    averaged over the channels."""
    import torch

    from ..training.avatar import ssim_terms

    with torch.no_grad():
        return ssim_terms(torch.from_numpy(a), torch.from_numpy(b)).mean(1)[0].numpy()


def scores(rendered: np.ndarray, target: np.ndarray, region: np.ndarray, ssim: np.ndarray) -> tuple:
    if region.sum() == 0:
        return float("nan"), float("nan")
    mse = float(np.mean((rendered[region] - target[region]) ** 2))
    return (float("inf") if mse == 0 else 10 * np.log10(1 / mse)), float(ssim[region].mean())


@dataclass
class Variant:
    name: str
    avatar: AvatarModel
    z: np.ndarray  # (frames, d_z)


def variants(avatar: AvatarModel, baseline: AvatarModel | None, capture, motion) -> list:
    if avatar.latents is None or avatar.dynamics is None:
        raise _core.DrapeError(f"{avatar.path}: evaluating needs the latent space and the dynamics (train-avatar writes both)")
    feats = latents.features(capture, extractor_name=avatar.latents.extractor, settings=dict(avatar.latents.settings))
    extracted = latents.encode(avatar.latents, feats)
    rolled = avatar.dynamics.rollout(motion).z
    out = [Variant(EXTRACTED, avatar, extracted), Variant(ROLLOUT, avatar, np.ascontiguousarray(rolled[: capture.frames])),
           Variant(STATIC, avatar, np.repeat(avatar.dynamics.z_ref[None], capture.frames, 0))]
    if baseline is not None:
        d = json.loads(baseline.gaussian_model.config_json)["latent_dim"]
        out.append(Variant(POSE_ONLY, baseline, np.zeros((capture.frames, d), np.float32)))
    return out


def evaluate(avatar_path: str, capture_paths, baseline_path: str | None = None, stride: int = 3, strip_frames: int = 5,
             progress=print) -> dict:
    """Figures per capture, camera group and method; and, per capture, a few frames of every
    method's render beside the ground truth from its first held-out camera (for the strip)."""
    avatar = load(avatar_path)
    avatar.require_gaussians()
    baseline = load(baseline_path) if baseline_path else None
    if baseline is not None:
        baseline.require_gaussians()
    results, pictures = [], []
    for path in capture_paths:
        capture = load_capture(path)
        motion = in_joint_order(capture.motion, avatar.rig.joint_names)
        if motion.fps != avatar.dynamics.frame_rate:
            raise _core.DrapeError(f"{path}: captured at {motion.fps:g} fps, the avatar runs at {avatar.dynamics.frame_rate:g}")
        vs = variants(avatar, baseline, capture, motion)
        frames = list(range(0, capture.frames, stride))
        groups = {"held-out cameras": capture.held_out_cameras, "training cameras": capture.training_cameras}
        sums = {g: {v.name: {"mask": [], "garment": [], "body": []} for v in vs} for g in groups}
        shown = frames[:: max(1, len(frames) // strip_frames)][:strip_frames]
        strip_camera = (capture.held_out_cameras or capture.training_cameras)[0]
        row = {"capture": str(path), "camera": strip_camera.name, "frames": shown, "images": {}}
        for k, f in enumerate(frames):
            clouds = {v.name: v.avatar.gaussians.posed(motion, v.z, first=f, count=1) for v in vs}
            for group, cameras in groups.items():
                for cam in cameras:
                    target = capture.image(cam, f).astype(np.float32) / 255
                    mask, garment = capture.mask(cam, f), garment_mask(capture, cam, f) & capture.mask(cam, f)
                    for v in vs:
                        g = clouds[v.name]
                        rgb = render_gaussians(*(g[n][0] for n in NAMES), cam).rgb
                        s = ssim_map(rgb, target)
                        sums[group][v.name]["mask"].append(scores(rgb, target, mask, s))
                        sums[group][v.name]["garment"].append(scores(rgb, target, garment, s))
                        sums[group][v.name]["body"].append(scores(rgb, target, mask & ~garment, s))
                        if cam is strip_camera and f in shown:
                            row["images"].setdefault(v.name, []).append(np.clip(rgb, 0, 1))
                    if cam is strip_camera and f in shown:
                        row["images"].setdefault("ground truth", []).append(target)
            progress(f"{path}: frame {k + 1}/{len(frames)}")
        figures = {}
        for group, per in sums.items():
            if not groups[group]:
                continue
            figures[group] = {name: {region: {"psnr": float(np.nanmean([s[0] for s in vals])),
                                              "ssim": float(np.nanmean([s[1] for s in vals]))}
                                     for region, vals in regions.items()} for name, regions in per.items()}
        results.append({"capture": str(path), "frames": len(frames), "stride": stride, "figures": figures,
                        "trained_on": avatar.provenance.trained_on})
        pictures.append(row)
    return {"avatar": avatar_path, "baseline": baseline_path, "captures": results,
            "methods": [v for v in METHODS if baseline is not None or v != POSE_ONLY]}, pictures


def strip(pictures: list, path: str) -> None:
    """Rows: ground truth, each method, then (i)'s error (|difference| x 3, where the light
    shows what it gets wrong); columns: the shown frames of each capture."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = ["ground truth", *METHODS]
    rows = [r for r in rows if r in pictures[0]["images"]]
    error = f"{EXTRACTED.split()[0]} error x3"
    for p in pictures:
        p["images"][error] = [np.clip(3 * np.abs(a - b), 0, 1) for a, b in zip(p["images"][EXTRACTED], p["images"]["ground truth"])]
    rows.append(error)
    cols = [(p, k) for p in pictures for k in range(len(p["frames"]))]
    fig, axes = plt.subplots(len(rows), len(cols), figsize=(1.3 * len(cols), 1.4 * len(rows)), squeeze=False)
    for r, name in enumerate(rows):
        for c, (p, k) in enumerate(cols):
            ax = axes[r][c]
            ax.imshow(p["images"][name][k])
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(f"{p['capture'].rstrip('/').split('/')[-1]}\nframe {p['frames'][k]}", fontsize=6)
            if c == 0:
                ax.set_ylabel(name, fontsize=6)
    fig.suptitle(f"Held-out captures, camera {pictures[0]['camera']}", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def markdown(results: dict, command: str, strip_path: str) -> str:
    lines = ["# Gaussian avatar evaluation", "", f"Command: `{command}`.", "",
             f"Avatar `{results['avatar']}`; pose-only baseline `{results['baseline'] or 'none'}`. Every figure comes "
             "from that command (python/drape/evaluation/avatar.py). PSNR (dB) and SSIM over the character's mask "
             "and over its two parts: the garment's region (the simulated skirt's triangles projected into the camera, "
             f"within the mask) and the rest, the body; every {results['captures'][0]['stride']}th frame. The avatar trained on: " + results["captures"][0]["trained_on"] + ".", ""]
    for r in results["captures"]:
        lines += [f"## {r['capture']}", ""]
        for group, per in r["figures"].items():
            lines += [f"{group}:", "", "| method | PSNR mask | SSIM mask | PSNR garment | SSIM garment | PSNR body | SSIM body |",
                      "|---|---|---|---|---|---|---|"]
            for name in results["methods"]:
                f = per[name]
                lines.append(f"| {name} | {f['mask']['psnr']:.2f} | {f['mask']['ssim']:.4f} | "
                             f"{f['garment']['psnr']:.2f} | {f['garment']['ssim']:.4f} | "
                             f"{f['body']['psnr']:.2f} | {f['body']['ssim']:.4f} |")
            lines.append("")
    lines += [f"![Ground truth and each method at the same frames]({strip_path})", ""]
    return "\n".join(lines)
