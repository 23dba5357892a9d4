"""`python3 -m drape bench dynamics`: the core's rollout against the PyTorch reference, same weights."""
from __future__ import annotations

import platform
import time

import numpy as np
import torch

from . import _core, procedural
from .models.dynamics import LatentDynamics
from .motion import pose_features

THREADS = 2


def _best_time(fn, repeats: int) -> float:
    fn()  # warm-up
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def _features(frames: int) -> np.ndarray:
    f = pose_features(procedural.walk_turn_stop(), "drape")
    return np.ascontiguousarray(np.resize(f, (frames, f.shape[1])))[None]


def _torch_variants(model: LatentDynamics, quick: bool):
    """Rollout callables (features, z0) -> z for each way of running PyTorch."""
    variants = {"eager": model}
    try:
        variants["torchscript"] = torch.jit.script(model)
    except Exception as e:  # recorded, not hidden: the JSON says why a variant is missing
        variants["torchscript"] = e
    if not quick:
        try:
            step = torch.compile(model.step, dynamic=False)

            def compiled(features, z0):
                f = model.standardize(features).expand(z0.shape[0], -1, -1)
                z, v = z0, torch.zeros_like(z0)
                for t in range(1, f.shape[1]):
                    z, v = step(f[:, t], z, v)
                return z
            variants["compile"] = compiled
        except Exception as e:
            variants["compile"] = e
    return variants


def bench_dynamics(frames: int = 2000, quick: bool = False) -> dict:
    torch.set_num_threads(THREADS)
    torch.manual_seed(0)
    model = LatentDynamics().init_at_rest().round_weights_to_bfloat16().eval()
    core = model.to_core()
    features = _features(frames)
    repeats = 2 if quick else 5
    out = {
        "benchmark": "latent dynamics rollout",
        "sizes": {"latent_dim": 128, "pose_features": 96, "width": 256, "hidden_layers": 4, "networks": 4},
        "frames": frames, "threads": THREADS, "cpu": platform.processor() or platform.machine(),
        "torch": torch.__version__, "core_march": _core.BUILD_ARCH, "cpp": {}, "pytorch": {}, "ratio": {},
    }
    variants = _torch_variants(model, quick)  # scripted and compiled once; compile specializes per batch
    for batch in (1, 16):
        z0 = np.zeros((batch, 128), np.float32)
        seconds = _best_time(lambda: _core.rollout(core, features, z0, threads=THREADS), repeats)
        out["cpp"][f"batch_{batch}"] = {"steps_per_s": frames / seconds, "latent_steps_per_s": batch * frames / seconds}

        tf, tz = torch.from_numpy(features), torch.from_numpy(z0)
        best_name, best_rate = None, 0.0
        for name, fn in variants.items():
            key = f"{name}_batch_{batch}"
            if isinstance(fn, Exception):
                out["pytorch"][key] = {"error": f"{type(fn).__name__}: {fn}"[:300]}
                continue
            # torch.compile is timed over fewer frames: its per-step Python loop dominates anyway.
            n = frames if name != "compile" else min(frames, 500)
            with torch.inference_mode():
                sec = _best_time(lambda: fn(tf[:, :n], tz), max(1, repeats // 2) if name == "compile" else repeats)
            rate = n / sec
            out["pytorch"][key] = {"steps_per_s": rate, "frames_timed": n}
            if rate > best_rate:
                best_name, best_rate = name, rate
        cpp_rate = out["cpp"][f"batch_{batch}"]["steps_per_s"]
        out["ratio"][f"batch_{batch}"] = {"cpp_over_best_pytorch": cpp_rate / best_rate, "best_pytorch": best_name}
    b1 = out["cpp"]["batch_1"]["steps_per_s"]
    out["goals"] = {"batch_1_steps_per_s_at_least_20000": b1 >= 20000,
                    "at_least_10x_pytorch": all(r["cpp_over_best_pytorch"] >= 10 for r in out["ratio"].values())}
    return out
