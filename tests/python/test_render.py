"""The core's splat renderer against the plain-PyTorch implementation of the same method, its
gradients against autograd's, the autograd.Function the trainer uses, and bad input."""
import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

import drape
from drape import rendering
from drape.models import splatting


def camera(width=120, height=90, z=4.0):
    w2c = np.eye(4)
    w2c[:3, :3] = [[0.98, 0.0, -0.2], [0.0, 1.0, 0.0], [0.2, 0.0, 0.98]]
    w2c[:3, :3] /= np.linalg.norm(w2c[:3, :3], axis=1, keepdims=True)
    w2c[2, 3] = z
    return SimpleNamespace(K=np.array([[100.0, 0, width / 2], [0, 100.0, height / 2], [0, 0, 1]]),
                           world_to_camera=w2c, width=width, height=height)


def scene(n=400, coefficients=9, seed=0):
    rng = np.random.default_rng(seed)
    return [a.astype(np.float32) for a in (rng.standard_normal((n, 3)) * 0.6, rng.standard_normal((n, 4)),
                                           0.02 + 0.1 * rng.random((n, 3)), rng.random(n),
                                           rng.standard_normal((n, coefficients, 3)) * 0.5)]


SETTINGS = [dict(background=(0.1, 0.2, 0.3)), dict(antialiased=True), dict(occluder=True)]


def _settings(s, cam):
    s = dict(s)
    if s.pop("occluder", False):
        occ = np.full((cam.height, cam.width), np.inf, np.float32)
        occ[:, : cam.width // 2] = 4.0
        s["occluder_depth"] = occ
    return s


@pytest.mark.parametrize("coefficients", [1, 4, 9, 16])
@pytest.mark.parametrize("setting", range(len(SETTINGS)))
def test_the_core_matches_the_pytorch_implementation(coefficients, setting, isa):
    kernels = drape._core.system()["kernels"]
    assert kernels["splat projection"] == kernels["splat blending"] == ("avx512" if isa == "amx" else isa)
    cam = camera()
    args, s = scene(coefficients=coefficients, seed=coefficients), _settings(SETTINGS[setting], cam)
    core = rendering.render_gaussians(*args, cam, **s)
    rgb, alpha, depth, median = splatting.render_reference(*map(torch.from_numpy, args), cam, **s)
    np.testing.assert_allclose(core.rgb, rgb.numpy(), atol=1e-4)
    np.testing.assert_allclose(core.alpha, alpha.numpy(), atol=1e-4)
    np.testing.assert_allclose(core.depth, depth.numpy(), rtol=1e-4, atol=1e-4)
    with np.errstate(invalid="ignore"):  # inf - inf where neither has a median
        same = (core.median_depth == median.numpy()) | (np.abs(core.median_depth - median.numpy()) < 1e-4)
    assert same.mean() > 0.999
    assert core.alpha.max() > 0.5 and core.visible > 300


@pytest.mark.parametrize("setting", range(len(SETTINGS)))
def test_the_core_gradients_match_autograd_on_the_pytorch_implementation(setting, isa):
    cam = camera()
    args, s = scene(seed=7), _settings(SETTINGS[setting], cam)
    tensors = [torch.tensor(a, requires_grad=True) for a in args]
    rgb, alpha, depth, _ = splatting.render_reference(*tensors, cam, **s)
    rng = np.random.default_rng(1)
    w = [rng.standard_normal(x.shape).astype(np.float32) for x in (rgb, alpha, depth)]
    ((rgb * torch.from_numpy(w[0])).sum() + (alpha * torch.from_numpy(w[1])).sum() +
     (depth * torch.from_numpy(w[2])).sum()).backward()
    grads = rendering.render_gaussians_backward(*args, cam, grad_rgb=w[0], grad_alpha=w[1], grad_depth=w[2], **s)
    for name, t in zip(("means", "rotations", "scales", "opacities", "sh"), tensors):
        expected = t.grad.numpy()
        assert np.abs(grads[name] - expected).max() <= 1e-4 * max(1.0, np.abs(expected).max()), name


def test_the_autograd_function_trains():
    cam = camera(48, 40)
    args = scene(n=60, coefficients=1, seed=3)
    target = rendering.render_gaussians(*args, cam).rgb
    moved = [torch.tensor(a, requires_grad=True) for a in args]
    with torch.no_grad():
        moved[0] += 0.05  # shifted means
    opt = torch.optim.Adam([moved[0]], lr=0.005)
    losses = []
    for _ in range(30):
        rgb, _, _ = splatting.render(*moved, cam)
        loss = ((rgb - torch.from_numpy(target)) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    assert losses[-1] < 0.5 * losses[0]


def test_bad_input_gets_named_errors():
    cam = camera()
    args = scene(n=5)
    bad = [a.copy() for a in args]
    bad[0][2, 1] = np.nan
    with pytest.raises(drape.DrapeError, match="Gaussian 2: its mean is not finite"):
        rendering.render_gaussians(*bad, cam)
    with pytest.raises(drape.DrapeError, match="sh must hold 1, 4, 9 or 16"):
        rendering.render_gaussians(*args[:4], np.zeros((5, 5, 3)), cam)
    with pytest.raises(drape.DrapeError, match="means must have shape"):
        rendering.render_gaussians(args[0][:4], *args[1:], cam)
    skewed = camera()
    skewed.K[0, 1] = 3
    with pytest.raises(drape.DrapeError, match="no skew"):
        rendering.render_gaussians(*args, skewed)
    with pytest.raises(drape.DrapeError, match="more than the limit"):
        rendering.render_gaussians(*args, cam, memory_limit=1 << 10)
    with pytest.raises(drape.DrapeError, match="grad_rgb must have shape"):
        rendering.render_gaussians_backward(*args, cam, grad_rgb=np.zeros((3, 3, 3)))


def test_ten_million_gaussians_render():
    n = 10_000_000
    rng = np.random.default_rng(0)
    means = rng.standard_normal((n, 3), dtype=np.float32)
    rotations = np.tile(np.float32([1, 0, 0, 0]), (n, 1))
    out = rendering.render_gaussians(means, rotations, np.full((n, 3), 0.01, np.float32), np.full(n, 0.5, np.float32),
                                     np.zeros((n, 1, 3), np.float32), camera(64, 48, z=6.0))
    assert out.visible > n // 2 and out.alpha.max() > 0.99 and np.isfinite(out.rgb).all()
    assert out.memory_bytes > n * 40  # reported, and it counts the projected Gaussians


def test_renders_are_written_as_png_and_exr(tmp_path):
    from PIL import Image
    cam = camera(48, 40)
    image = rendering.render_gaussians(*scene(n=50, coefficients=1, seed=2), cam)
    rendering.write_image(tmp_path / "a.png", image)
    png = np.asarray(Image.open(tmp_path / "a.png"))
    assert png.shape == (40, 48, 4)
    np.testing.assert_allclose(png[..., 3] / 255, image.alpha, atol=1 / 255)
    rendering.write_image(tmp_path / "a.exr", image)
    assert (tmp_path / "a.exr").stat().st_size > 40 * 48 * 6 * 2
    with pytest.raises(drape.DrapeError, match="write images as .png or .exr"):
        rendering.write_image(tmp_path / "a.tif", image)


def test_gradients_come_back_in_the_shapes_given():
    cam = camera(32, 24)
    means, rotations, scales, opacities, sh = scene(n=20, coefficients=1, seed=5)
    leaves = [torch.tensor(a, requires_grad=True) for a in (means, rotations, scales, opacities[:, None], sh[:, 0])]
    rgb, alpha, _ = splatting.render(*leaves, cam)
    (rgb.sum() + alpha.sum()).backward()
    for t in leaves:
        assert t.grad.shape == t.shape and torch.isfinite(t.grad).all()
    assert leaves[4].grad.abs().sum() > 0


def test_absurd_thread_counts_are_capped():
    out = rendering.render_gaussians(*scene(n=50), camera(32, 24), threads=100_000)
    assert out.visible > 0


def test_a_render_reports_the_time_of_each_stage():
    import time
    cam = camera()
    start = time.perf_counter()
    image = rendering.render_gaussians(*scene(n=3000), cam)
    wall_ms = 1e3 * (time.perf_counter() - start)
    assert set(image.stage_ms) == {"project", "sort", "bin", "blend"}
    assert all(t >= 0 for t in image.stage_ms.values()) and image.stage_ms["blend"] > 0
    assert sum(image.stage_ms.values()) <= wall_ms


def test_the_backward_pass_reuses_a_kept_forward_state_exactly():
    cam = camera()
    args = scene(n=2000, seed=4)
    grad = np.random.default_rng(5).standard_normal((cam.height, cam.width, 3)).astype(np.float32)
    kept = rendering.render_gaussians(*args, cam, threads=1, keep_state=True)
    assert rendering.render_gaussians(*args, cam).state is None
    fresh = rendering.render_gaussians_backward(*args, cam, grad_rgb=grad, threads=1)
    reused = rendering.render_gaussians_backward(*args, cam, grad_rgb=grad, threads=1, state=kept.state)
    for name in ("means", "rotations", "scales", "opacities", "sh"):
        np.testing.assert_array_equal(reused[name], fresh[name], err_msg=name)  # one thread: the same order
    assert np.abs(fresh["means"]).max() > 0
    # A state of another render is refused, by count and by image size.
    with pytest.raises(drape.DrapeError, match="another render"):
        rendering.render_gaussians_backward(*scene(n=1999, seed=4), cam, grad_rgb=grad, state=kept.state)
    small = camera(width=60, height=40)
    with pytest.raises(drape.DrapeError, match="another render"):
        rendering.render_gaussians_backward(*args, small, grad_rgb=grad[:40, :60], state=kept.state)
    # ... by camera (the same size, moved) and by occluders.
    moved = camera(z=4.5)
    with pytest.raises(drape.DrapeError, match="another render"):
        rendering.render_gaussians_backward(*args, moved, grad_rgb=grad, state=kept.state)
    wall = np.full((cam.height, cam.width), 4.0, np.float32)
    with pytest.raises(drape.DrapeError, match="another render"):
        rendering.render_gaussians_backward(*args, cam, grad_rgb=grad, occluder_depth=wall, state=kept.state)
    walled = rendering.render_gaussians(*args, cam, occluder_depth=wall, keep_state=True)
    with pytest.raises(drape.DrapeError, match="another render"):
        rendering.render_gaussians_backward(*args, cam, grad_rgb=grad, occluder_depth=wall + 1, state=walled.state)


def test_the_autograd_function_gives_the_same_gradients_as_a_fresh_backward_pass():
    cam = camera()
    args = scene(n=1500, seed=6)
    leaves = [torch.from_numpy(a).requires_grad_(True) for a in args]
    rgb, alpha, depth = splatting.render(*leaves, cam, threads=1)
    (rgb.sum() + alpha.sum()).backward()
    fresh = rendering.render_gaussians_backward(*args, cam, grad_rgb=np.ones_like(rgb.detach().numpy()),
                                                grad_alpha=np.ones_like(alpha.detach().numpy()), threads=1)
    for leaf, name in zip(leaves, ("means", "rotations", "scales", "opacities", "sh")):
        np.testing.assert_array_equal(leaf.grad.numpy(), fresh[name], err_msg=name)



def test_repeated_renders_reuse_their_pages():
    """benchmarks/render_calls.py at bench render's scene: after the first call of a size, the
    forward and backward passes take their large buffers from the pool, not from fresh pages
    (without it each call took 4-12k page faults, the first 10-25k)."""
    script = Path(__file__).resolve().parents[2] / "benchmarks" / "render_calls.py"
    r = subprocess.run([sys.executable, str(script), "--calls", "3", "--width", "512", "--height", "512"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    calls = json.loads(r.stdout)["calls"]
    first = calls[0]["forward_faults"] + calls[0]["backward_faults"]
    assert first > 2000, calls  # fresh pages at the first call: the count measures something
    for later in calls[1:]:
        assert later["forward_faults"] + later["backward_faults"] < first / 20, calls
    assert all(c["forward_ms"] > 0 and c["backward_ms"] > 0 for c in calls)
