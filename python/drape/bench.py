"""`python3 -m drape bench dynamics`: the core's rollout against the PyTorch reference, same weights."""
from __future__ import annotations

import copy
import time

import numpy as np
import torch

from . import _core, procedural
from .models.dynamics import LatentDynamics
from .motion import pose_features
from .timing import best_time as _best_time

THREADS = 2


def _features(frames: int) -> np.ndarray:
    f = pose_features(procedural.walk_turn_stop(), "drape")
    return np.ascontiguousarray(np.resize(f, (frames, f.shape[1])))[None]


def _torch_variants(model: LatentDynamics, quick: bool):
    """Rollout callables (features, z0) -> z for each way of running PyTorch, and the dtype each
    takes. bfloat16 computes in lower precision than the reference (its numbers differ); it is
    timed so that PyTorch's fastest way counts, whatever its precision."""
    variants = {"eager": (model, torch.float32)}
    try:
        variants["torchscript"] = (torch.jit.script(model), torch.float32)
    except Exception as e:  # recorded, not hidden: the JSON says why a variant is missing
        variants["torchscript"] = (e, None)
    if not quick:
        try:
            variants["torchscript_bfloat16"] = (torch.jit.script(copy.deepcopy(model).to(torch.bfloat16)), torch.bfloat16)
        except Exception as e:
            variants["torchscript_bfloat16"] = (e, None)
        try:
            step = torch.compile(model.step, dynamic=False)

            def compiled(features, z0):
                f = model.standardize(features).expand(z0.shape[0], -1, -1)
                z, v = z0, torch.zeros_like(z0)
                for t in range(1, f.shape[1]):
                    z, v = step(f[:, t], z, v)
                return z
            variants["compile"] = (compiled, torch.float32)
        except Exception as e:
            variants["compile"] = (e, None)
    return variants


def bench_dynamics(frames: int = 2000, quick: bool = False) -> dict:
    """Steps per second of the core and of each PyTorch variant, batch 1 and 16. The repeats
    take turns (core, then every variant, then the core again...), so a slow spell of this shared
    machine falls on all of them rather than on one; each figure is its best repeat."""
    torch.set_num_threads(THREADS)
    torch.manual_seed(0)
    # Shipped models store bfloat16 weight values (the trainer rounds them); PyTorch runs the
    # same values in float32.
    model = LatentDynamics().init_at_rest().round_weights_to_bfloat16().eval()
    core = model.to_core()
    features = _features(frames)
    repeats = 2 if quick else 5
    out = {
        "benchmark": "latent dynamics rollout",
        "sizes": {"latent_dim": 128, "pose_features": 96, "width": 256, "hidden_layers": 4, "networks": 4},
        "frames": frames, "threads": THREADS, "system": _core.system(),
        "torch": torch.__version__, "core_bf16_weights": core.bf16_weights,
        "cpp": {}, "pytorch": {}, "ratio": {},
    }
    variants = _torch_variants(model, quick)  # scripted and compiled once; compile specializes per batch
    for batch in (1, 16):
        z0 = np.zeros((batch, 128), np.float32)
        timed = {"cpp": (frames, lambda: _core.rollout(core, features, z0, threads=THREADS))}
        for name, (fn, dtype) in variants.items():
            if isinstance(fn, Exception):
                out["pytorch"][f"{name}_batch_{batch}"] = {"error": f"{type(fn).__name__}: {fn}"[:300]}
                continue
            # torch.compile is timed over fewer frames: its per-step Python loop dominates anyway.
            n = frames if name != "compile" else min(frames, 500)
            tf, tz = torch.from_numpy(features[:, :n]).to(dtype), torch.from_numpy(z0).to(dtype)
            timed[name] = (n, lambda fn=fn, tf=tf, tz=tz: fn(tf, tz))
        best = {name: float("inf") for name in timed}
        with torch.inference_mode():
            for _, fn in timed.values():
                fn()  # warm-up
            for _ in range(repeats):
                for name, (_, fn) in timed.items():
                    time.sleep(0.05)  # PyTorch's OpenMP threads spin a while after each run
                    start = time.perf_counter()
                    fn()
                    best[name] = min(best[name], time.perf_counter() - start)
        rates = {name: n / best[name] for name, (n, _) in timed.items()}
        out["cpp"][f"batch_{batch}"] = {"steps_per_s": rates["cpp"], "latent_steps_per_s": batch * rates["cpp"]}
        for name, (n, _) in timed.items():
            if name != "cpp":
                out["pytorch"][f"{name}_batch_{batch}"] = {"steps_per_s": rates[name], "frames_timed": n}
        best_name = max((name for name in timed if name != "cpp"), key=rates.get)
        out["ratio"][f"batch_{batch}"] = {"cpp_over_best_pytorch": rates["cpp"] / rates[best_name],
                                          "best_pytorch": best_name}
    b1 = out["cpp"]["batch_1"]["steps_per_s"]
    out["goals"] = {"batch_1_steps_per_s_at_least_20000": b1 >= 20000,
                    "at_least_10x_pytorch": all(r["cpp_over_best_pytorch"] >= 10 for r in out["ratio"].values())}
    return out
