"""`python3 -m drape bench render`: the core's splat renderer against the same method in plain
PyTorch (models/splatting.render_reference), on the same avatar-like scene, forward and forward
plus backward, at the paper's quarter resolution and at 512 x 512."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import torch

from . import _core, character, rendering
from .bench import THREADS, _best_time
from .models import splatting
RESOLUTIONS = ((1334, 1152), (512, 512))


def avatar_layout(n: int = 262144, seed: int = 0) -> list:
    """n surfel-like Gaussians spread evenly over Drape's default body (as a 512 x 512 UV map
    would anchor them): flat along the surface normal, about as wide as their spacing, mostly
    opaque, with degree-2 SH colours (the paper's). Returns means, rotations, scales, opacities, sh."""
    rng = np.random.default_rng(seed)
    body = character.body_mesh()
    v, t = np.asarray(body.positions, np.float64), np.asarray(body.triangles)
    e1, e2 = v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]
    cross = np.cross(e1, e2)
    area = np.linalg.norm(cross, axis=1) / 2
    tri = rng.choice(len(t), size=n, p=area / area.sum())
    a, b = rng.random(n), rng.random(n)
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    means = v[t[tri, 0]] + a[:, None] * e1[tri] + b[:, None] * e2[tri]
    normal = cross[tri] / np.linalg.norm(cross[tri], axis=1, keepdims=True)
    tangent = e1[tri] / np.linalg.norm(e1[tri], axis=1, keepdims=True)
    R = np.stack([tangent, np.cross(normal, tangent), normal], axis=2)  # columns: the Gaussian's axes
    quat = _quaternions(R)
    spacing = np.sqrt(area.sum() / n)
    scales = spacing * np.stack([0.5 + 0.5 * rng.random(n), 0.5 + 0.5 * rng.random(n), np.full(n, 0.1)], axis=1)
    opacities = 0.6 + 0.4 * rng.random(n)
    sh = 0.1 * rng.standard_normal((n, 9, 3))
    sh[:, 0] += (np.array([0.8, 0.6, 0.5]) - 0.5) / 0.28209479177387814
    return [np.ascontiguousarray(x, dtype=np.float32) for x in (means, quat, scales, opacities, sh)]


def _quaternions(R: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations -> (n, 4) w-x-y-z, from the largest of the four squared components."""
    tr = np.trace(R, axis1=1, axis2=2)
    sq = np.stack([1 + tr, 1 + 2 * R[:, 0, 0] - tr, 1 + 2 * R[:, 1, 1] - tr, 1 + 2 * R[:, 2, 2] - tr], 1) / 4
    big = np.argmax(sq, axis=1)
    s = 2 * np.sqrt(sq[np.arange(len(R)), big])
    off = {(1, 2): R[:, 2, 1] - R[:, 1, 2], (0, 2): R[:, 0, 2] - R[:, 2, 0], (0, 1): R[:, 1, 0] - R[:, 0, 1]}
    sym = {(1, 2): R[:, 2, 1] + R[:, 1, 2], (0, 2): R[:, 0, 2] + R[:, 2, 0], (0, 1): R[:, 1, 0] + R[:, 0, 1]}
    q = np.empty((len(R), 4))
    rows = [  # w, x, y, z when the largest squared component is w, x, y or z
        lambda: (s / 4, off[(1, 2)] / s, off[(0, 2)] / s, off[(0, 1)] / s),
        lambda: (off[(1, 2)] / s, s / 4, sym[(0, 1)] / s, sym[(0, 2)] / s),
        lambda: (off[(0, 2)] / s, sym[(0, 1)] / s, s / 4, sym[(1, 2)] / s),
        lambda: (off[(0, 1)] / s, sym[(0, 2)] / s, sym[(1, 2)] / s, s / 4)]
    for k, row in enumerate(rows):
        pick = big == k
        q[pick] = np.stack(row(), 1)[pick]
    return q


def frontal_camera(width: int, height: int) -> SimpleNamespace:
    """3 m in front of the body (facing +Z), its 1.9 m filling 90 % of the image height."""
    f = 0.9 * height * 3.0 / 1.9
    w2c = np.diag([1.0, -1.0, -1.0, 1.0])  # OpenCV axes looking along -Z: x along +X, y down, z along -Z
    w2c[:3, 3] = -w2c[:3, :3] @ np.array([0.0, 0.9, 3.0])
    return SimpleNamespace(K=np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1.0]]), world_to_camera=w2c,
                           width=width, height=height)


def _best_ms(fn, repeats: int) -> float:
    return 1e3 * _best_time(fn, repeats)


def bench_render(quick: bool = False, n: int = 262144) -> dict:
    torch.set_num_threads(THREADS)
    scene = avatar_layout(n)
    tensors = [torch.from_numpy(a) for a in scene]
    out = {"benchmark": "splat renderer", "gaussians": n, "sh_degree": 2, "threads": THREADS,
           "system": _core.system(), "torch": torch.__version__, "resolutions": {}}
    repeats = 1 if quick else 5
    for width, height in RESOLUTIONS:
        cam = frontal_camera(width, height)
        image = rendering.render_gaussians(*scene, cam, threads=THREADS)
        grad = np.ones((height, width, 3), np.float32) / (3 * width * height)  # of rgb.mean(), as the peer's
        # The stages of the fastest forward render (each stage's wall time, 2 threads).
        renders = []
        forward = _best_ms(lambda: renders.append(rendering.render_gaussians(*scene, cam, threads=THREADS).stage_ms),
                           repeats)
        stages = min(renders, key=lambda r: sum(r.values()))
        # As training runs it: the forward render keeps its state, and the backward pass reuses it.
        def forward_backward():
            kept = rendering.render_gaussians(*scene, cam, threads=THREADS, keep_state=True)
            rendering.render_gaussians_backward(*scene, cam, grad_rgb=grad, threads=THREADS, state=kept.state)
        both = _best_ms(forward_backward, repeats)

        def torch_forward():
            with torch.no_grad():
                splatting.render_reference(*tensors, cam)

        def torch_both():
            leaves = [t.clone().requires_grad_(True) for t in tensors]
            rgb = splatting.render_reference(*leaves, cam)[0]
            rgb.mean().backward()

        t_forward, t_both = _best_ms(torch_forward, 1), _best_ms(torch_both, 1)
        out["resolutions"][f"{width}x{height}"] = {
            "visible": image.visible, "intersections": image.intersections, "coverage": float(image.alpha.mean()),
            "drape_forward_ms": forward, "drape_stage_ms": stages, "drape_forward_backward_ms": both,
            "pytorch_forward_ms": t_forward, "pytorch_forward_backward_ms": t_both,
            "ratio_forward": t_forward / forward, "ratio_forward_backward": t_both / both}
    quarter = out["resolutions"]["1334x1152"]
    # Issue 17's goals (2 threads, each resolution), and the first renderer issue's.
    out["goals"] = {"forward_at_most_60_ms": all(r["drape_forward_ms"] <= 60 for r in out["resolutions"].values()),
                    "backward_at_most_3x_forward": all(r["drape_forward_backward_ms"] - r["drape_forward_ms"]
                                                       <= 3 * r["drape_forward_ms"] for r in out["resolutions"].values()),
                    "forward_at_most_150_ms_at_1334x1152": quarter["drape_forward_ms"] <= 150,
                    "at_least_20x_pytorch_forward": quarter["ratio_forward"] >= 20}
    return out
