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


def _step_flops(core) -> int:
    """Floating-point operations of one step of one batch row: every layer of the four networks
    (the first layer's pose part included, though the core computes it 64 frames at a time)."""
    sizes = core.layer_sizes.values()
    return sum(2 * a * b for net in sizes for a, b in zip(net[:-1], net[1:]))


def _read_bandwidth(nbytes: int) -> float:
    """One core's read rate (GB/s) over an array of `nbytes`, as NumPy's vectorized max reads it:
    the rate a rollout step's weight stream can hope for when that is what each thread reads."""
    a = np.ones(max(int(nbytes) // 4, 1024), np.float32)
    return a.nbytes / _best_time(lambda: np.maximum.reduce(a), 50) / 1e9


def _hardware(core, out: dict) -> dict:
    """What the machine allows, measured in this run, and the fraction each path reaches: at batch
    16 the FLOP rate against the fp32 GEMM peak (2 threads); at batch 1, where each step streams
    the weights from cache, each thread's share of the bytes against one core's read rate."""
    from .bench_decoder import worker_peak

    peak = worker_peak()["gflops"]
    per_thread = core.step_weight_bytes / THREADS
    read = _read_bandwidth(per_thread)
    flops = _step_flops(core)
    fractions = {}
    for path, rates in out["cpp_by_path"].items():
        b1, b16 = rates["batch_1"], rates["batch_16"]
        fractions[path] = {
            "batch_16_gflops": 16 * b16 * flops / 1e9,
            "batch_16_fraction_of_gemm_peak": 16 * b16 * flops / 1e9 / peak,
            "batch_1_weight_gb_per_s_per_thread": b1 * per_thread / 1e9,
            "batch_1_fraction_of_read_rate": b1 * per_thread / 1e9 / read,
        }
    return {"gemm_peak_gflops": peak, "read_gb_per_s_one_core": read, "step_flops_per_row": flops,
            "step_weight_bytes": core.step_weight_bytes, "by_path": fractions}


def bench_dynamics(frames: int = 2000, quick: bool = False) -> dict:
    """Steps per second of the core on each instruction-set path this CPU has, and of each PyTorch
    variant, batch 1 and 16. The repeats take turns (each core path, then every variant, then the
    core again...), so a slow spell of this shared machine falls on all of them rather than on
    one; each figure is its best repeat."""
    torch.set_num_threads(THREADS)
    torch.manual_seed(0)
    # Shipped models store bfloat16 weight values (the trainer rounds them); PyTorch runs the
    # same values in float32.
    model = LatentDynamics().init_at_rest().round_weights_to_bfloat16().eval()
    core = model.to_core()
    features = _features(frames)
    repeats = 2 if quick else 5
    paths = _core.system()["cpu_paths"]
    out = {
        "benchmark": "latent dynamics rollout",
        "sizes": {"latent_dim": 128, "pose_features": 96, "width": 256, "hidden_layers": 4, "networks": 4},
        "frames": frames, "threads": THREADS, "system": _core.system(),
        "torch": torch.__version__, "core_bf16_weights": core.bf16_weights,
        "cpp": {}, "cpp_by_path": {p: {} for p in paths}, "pytorch": {}, "ratio": {},
    }
    variants = _torch_variants(model, quick)  # scripted and compiled once; compile specializes per batch
    before = _core.system()["active_path"]
    try:
        for batch in (1, 16):
            z0 = np.zeros((batch, 128), np.float32)
            timed = {}
            for path in paths:
                def run(path=path):
                    _core.force_isa(path)
                    return _core.rollout(core, features, z0, threads=THREADS)
                timed[f"cpp:{path}"] = (frames, run)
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
            torch_names = [name for name in timed if not name.startswith("cpp:")]
            best_name = max(torch_names, key=rates.get)
            for path in paths:
                rate = rates[f"cpp:{path}"]
                out["cpp_by_path"][path][f"batch_{batch}"] = rate
                out["ratio"].setdefault(path, {})[f"batch_{batch}"] = {
                    "cpp_over_best_pytorch": rate / rates[best_name], "best_pytorch": best_name}
            rate = rates[f"cpp:{before}"]
            out["cpp"][f"batch_{batch}"] = {"path": before, "steps_per_s": rate, "latent_steps_per_s": batch * rate}
            for name in torch_names:
                out["pytorch"][f"{name}_batch_{batch}"] = {"steps_per_s": rates[name], "frames_timed": timed[name][0]}
    finally:
        _core.force_isa(before)
    out["hardware"] = _hardware(core, out)
    # Issue 17's goals, for the AVX2 path (most artists' CPUs have it and no AMX).
    if "avx2" in paths:
        r = out["ratio"]["avx2"]
        out["goals_avx2"] = {
            "batch_1_at_least_20000_steps_per_s": out["cpp_by_path"]["avx2"]["batch_1"] >= 20000,
            "batch_1_at_least_5x_best_pytorch": r["batch_1"]["cpp_over_best_pytorch"] >= 5,
            "batch_16_at_least_3x_best_pytorch": r["batch_16"]["cpp_over_best_pytorch"] >= 3,
        }
    return out
