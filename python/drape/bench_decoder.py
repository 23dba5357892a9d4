"""`python3 -m drape bench decoder`: the core's decoder against the PyTorch reference on the same
weights (2 threads, batch 1), for the paper's config and the shipped one; this machine's fp32
GEMM peak measured in the same run; peak memory of each; and a whole frame of the shipped
avatar (decode, skin, render at 1334 x 1152).

Each measurement runs in its own process (`python3 -m drape.bench_decoder WORKER ...`), so its
peak memory is its own; the weights travel between them as an .npz of the reference's tensors.
"""
from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

from .timing import best_time as _best

THREADS = 2
JOINTS = 21  # Drape's default skeleton


def _peak_rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def _inputs(config):
    rng = np.random.default_rng(0)
    return rng.normal(size=6 * config.joints).astype(np.float32), rng.normal(size=config.latent_dim).astype(np.float32)


def _model(name: str):
    import torch

    from .models.decoder import AvatarDecoder, PoseEncoder, preset

    torch.manual_seed(0)
    config = preset(name, JOINTS)
    model = torch.nn.Module()
    model.encoder, model.decoder = PoseEncoder(config), AvatarDecoder(config)
    with torch.no_grad():
        torch.nn.init.normal_(model.decoder.head.weight, std=0.01)  # not the zero start: real work
    return config, model.eval()


def worker_peak() -> dict:
    """fp32 GEMM rate at sizes like the decoder's, the best of PyTorch's BLAS and NumPy's (their
    libraries differ, and either may be the faster on a given CPU)."""
    import torch

    torch.set_num_threads(THREADS)
    rates = {}
    for m, k, n in ((4096, 1024, 1024), (2048, 2048, 2048), (16384, 1152, 256)):
        a, b = torch.randn(m, k), torch.randn(k, n)
        flops = 2 * m * k * n
        rates[f"torch {m}x{k}x{n}"] = flops / _best(lambda: torch.mm(a, b), 5) / 1e9
        an, bn = a.numpy(), b.numpy()
        rates[f"numpy {m}x{k}x{n}"] = flops / _best(lambda: an @ bn, 5) / 1e9
    return {"gflops": max(rates.values()), "by_size": rates}


def worker_export(name: str, path: str) -> dict:
    from .models.decoder import folded_state

    config, model = _model(name)
    np.savez(path, **folded_state(model))
    return {"config": config.to_dict()}


def worker_core(name: str, path: str, repeats: int) -> dict:
    from . import _core
    from .models.decoder import preset

    config = preset(name, JOINTS)
    tensors = dict(np.load(path))
    n = 1
    tensors.update(offsets=np.zeros((n, 3), np.float32), rotations=np.tile(np.float32([1, 0, 0, 0]), (n, 1)),
                   log_scales=np.zeros((n, 3), np.float32), opacity_logits=np.zeros(n, np.float32),
                   colours=np.zeros((n, 3), np.float32))
    decoder = _core.AvatarDecoder(_core.GaussianAvatarModel(json.dumps(config.to_dict()), np.zeros(1, np.int32), tensors))
    del tensors
    pose, z = _inputs(config)
    seconds = _best(lambda: decoder.run(pose, z, threads=THREADS), repeats)
    return {"seconds": seconds, "peak_rss_mb": _peak_rss_mb()}


def worker_torch(name: str, repeats: int, compile_: bool) -> dict:
    import torch

    torch.set_num_threads(THREADS)
    config, model = _model(name)
    pose, z = (torch.from_numpy(a)[None] for a in _inputs(config))
    run = lambda m: m.decoder(m.encoder(pose), z)
    out = {}
    with torch.inference_mode():
        out["eager"] = _best(lambda: run(model), repeats)
        if compile_:
            try:
                compiled = torch.compile(lambda p, zz: model.decoder(model.encoder(p), zz), dynamic=False)
                started = time.perf_counter()
                compiled(pose, z)
                out["compile_seconds_to_compile"] = time.perf_counter() - started
                out["compile"] = _best(lambda: compiled(pose, z), repeats)
            except Exception as e:  # recorded, not hidden
                out["compile_error"] = f"{type(e).__name__}: {e}"[:300]
    out["peak_rss_mb"] = _peak_rss_mb()
    return out


def worker_frame(avatar_path: str, repeats: int) -> dict:
    """A whole frame of an avatar: decode, canonical Gaussians and skinning, render."""
    from . import _core, procedural
    from .avatar import load
    from .render_avatar import cameras_for, motion_on_rig
    from .rendering import render_gaussians

    avatar = load(avatar_path)
    gaussians = avatar.require_gaussians()
    motion = motion_on_rig(procedural.walk_turn_stop(), avatar.rig, 30.0)
    config = json.loads(avatar.gaussian_model.config_json)
    z = np.zeros((motion.frames, config["latent_dim"]), np.float32)
    view = cameras_for("front", motion, avatar.rig, 1334, 1152)[100]
    decoder = _core.AvatarDecoder(avatar.gaussian_model)
    pose = _core.pose_input(avatar.rig, motion)[100]
    decode = _best(lambda: decoder.run(pose, z[100], threads=THREADS), repeats)
    posed = _best(lambda: gaussians.posed(motion, z, threads=THREADS, first=100, count=1), repeats)
    g = gaussians.posed(motion, z, threads=THREADS, first=100, count=1)
    names = ("means", "rotations", "scales", "opacities", "sh")
    render = _best(lambda: render_gaussians(*(g[n][0] for n in names), view, threads=THREADS), repeats)
    return {"gaussians": len(gaussians), "decode_s": decode, "decode_and_skin_s": posed, "render_s": render,
            "frame_s": posed + render, "resolution": [1334, 1152], "avatar": avatar_path}


def _run(*args, timeout=1800) -> dict:
    # NumPy's OpenBLAS would otherwise take every core of a larger machine for the peak.
    env = {**os.environ, "OPENBLAS_NUM_THREADS": str(THREADS)}
    r = subprocess.run([sys.executable, "-m", "drape.bench_decoder", *map(str, args)], capture_output=True, text=True,
                       timeout=timeout, env=env)
    if r.returncode != 0:
        return {"error": (r.stderr or r.stdout).strip()[-500:]}
    return json.loads(r.stdout.strip().splitlines()[-1])


def bench_decoder(quick: bool = False, avatar: str | None = None, progress=lambda line: None) -> dict:
    from .models.decoder import math_flops, preset

    # The small config's frames take milliseconds: more of them for a best that holds still.
    repeats = {"paper": 1, "small": 3} if quick else {"paper": 3, "small": 30}
    out = {"machine": platform.processor() or platform.machine(), "threads": THREADS, "batch": 1}
    progress("measuring the GEMM peak")
    out["gemm_peak"] = _run("peak")
    peak = out["gemm_peak"].get("gflops", float("nan"))
    for name in (("small",) if quick else ("paper", "small")):
        progress(f"{name} config")
        flops = math_flops(preset(name, JOINTS))
        with tempfile.TemporaryDirectory() as tmp:
            weights = os.path.join(tmp, "weights.npz")
            _run("export", name, weights)
            core = _run("core", name, weights, repeats[name])
        ref = _run("torch", name, repeats[name], int(not quick))
        best_torch = min(v for k, v in ref.items() if k in ("eager", "compile"))
        entry = {"gflop_per_frame": flops / 1e9, "core": core, "pytorch": ref}
        if "seconds" in core:
            entry["core_gflops"] = flops / core["seconds"] / 1e9
            entry["core_fraction_of_peak"] = entry["core_gflops"] / peak
            entry["speedup_over_best_pytorch"] = best_torch / core["seconds"]
        out[name] = entry
    if avatar is not None and os.path.exists(avatar):
        progress("a whole frame")
        out["frame"] = _run("frame", avatar, repeats["small"])
    return out


if __name__ == "__main__":
    kind, rest = sys.argv[1], sys.argv[2:]
    workers = {"peak": lambda: worker_peak(), "export": lambda: worker_export(rest[0], rest[1]),
               "core": lambda: worker_core(rest[0], rest[1], int(rest[2])),
               "torch": lambda: worker_torch(rest[0], int(rest[1]), bool(int(rest[2]))),
               "frame": lambda: worker_frame(rest[0], int(rest[1]))}
    print(json.dumps(workers[kind]()))
