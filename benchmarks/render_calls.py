"""The renderer call by call: forward and backward wall time, the time outside the stages, and
the page faults each call takes, for drape bench render's scene (docs/benchmarks.md, "Pooled
buffers"). The first call of a size takes fresh pages; later ones should take none.

    .venv/bin/python benchmarks/render_calls.py [--calls 12] [--width 1334 --height 1152]
"""
import argparse
import json
import resource
import time

import numpy as np

from drape import bench_render, rendering


def faults() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calls", type=int, default=12)
    parser.add_argument("--width", type=int, default=1334)
    parser.add_argument("--height", type=int, default=1152)
    parser.add_argument("--threads", type=int, default=bench_render.THREADS)
    args = parser.parse_args()
    if args.calls < 1:
        parser.error("--calls must be at least 1")
    scene = bench_render.avatar_layout()
    cam = bench_render.frontal_camera(args.width, args.height)
    grad = np.ones((args.height, args.width, 3), np.float32) / (3 * args.width * args.height)
    calls = []
    for _ in range(args.calls):
        f0, t0 = faults(), time.perf_counter()
        kept = rendering.render_gaussians(*scene, cam, threads=args.threads, keep_state=True)
        f1, t1 = faults(), time.perf_counter()
        rendering.render_gaussians_backward(*scene, cam, grad_rgb=grad, threads=args.threads, state=kept.state)
        f2, t2 = faults(), time.perf_counter()
        forward = 1e3 * (t1 - t0)
        calls.append({"forward_ms": round(forward, 2), "outside_stages_ms": round(forward - sum(kept.stage_ms.values()), 2),
                      "forward_faults": f1 - f0, "backward_ms": round(1e3 * (t2 - t1), 2), "backward_faults": f2 - f1,
                      "stage_ms": {k: round(v, 2) for k, v in kept.stage_ms.items()}})
        del kept
    later = calls[1:] or calls
    print(json.dumps({"width": args.width, "height": args.height, "threads": args.threads,
                      "forward_ms_min": min(c["forward_ms"] for c in later),
                      "forward_ms_median": float(np.median([c["forward_ms"] for c in later])),
                      "backward_ms_min": min(c["backward_ms"] for c in later),
                      "backward_ms_median": float(np.median([c["backward_ms"] for c in later])),
                      "calls": calls}, indent=1))


if __name__ == "__main__":
    main()
