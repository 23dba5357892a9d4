"""`python3 -m drape bench batch`: a 24-shot batch (bake, then render chunks) on a local Dask
cluster of 1 and of 2 worker processes, from empty outputs each time: throughput, and each
task's overhead (what the engine adds: scheduling, the wait for a free worker left out)
against the task's own work; and what a process-per-task engine (OpenJD, Flamenco) adds, a
`drape batch --task` run of a task that is done. Draws which worker ran what when."""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from . import _core, procedural
from .motion import write_bvh

SHOTS, FRAMES, CHUNK, RESOLUTION = 24, 30, 10, 128
AVATAR = Path(__file__).resolve().parents[2] / "examples" / "drape-avatar.glb"


def shot_list(folder: Path, out: str, shots: int = SHOTS) -> Path:
    """`shots` shots of Drape's walk, each a different stretch of it and its own stiffness."""
    write_bvh(folder / "walk.bvh", procedural.walk_turn_stop())
    entries = "".join(f'\n[[shots]]\nname = "shot{k:02d}"\nframes = [{4 * k}, {4 * k + FRAMES - 1}]\n'
                      f"stiffness = {0.5 + k / 8:g}\n" for k in range(shots))
    path = folder / f"{out}.toml"
    path.write_text(f'out = "{out}"\nchunk = {CHUNK}\n[defaults]\navatar = "{AVATAR}"\nmotion = "walk.bvh"\n'
                    f"resolution = [{RESOLUTION}, {RESOLUTION}]\n" + entries)
    return path


def bench_batch(quick: bool = False, picture: str | None = None, progress=print) -> dict:
    from .farm import dask_engine, plan as farm_plan, shots as farm_shots

    shots = 4 if quick else SHOTS
    results = {"shots": shots, "frames_per_shot": FRAMES, "chunk": CHUNK, "resolution": RESOLUTION,
               "cpu": os.cpu_count(), "runs": {}}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for workers in (1, 2):
            plan = farm_plan.make_plan(farm_shots.load(shot_list(folder, f"w{workers}", shots)))
            progress(f"{len(plan.tasks)} tasks on {workers} worker(s)")
            started = time.perf_counter()
            summary = dask_engine.run(plan, workers=workers, progress=lambda line: None)
            wall = time.perf_counter() - started  # with the cluster's start and stop
            if summary["failed"]:
                raise _core.DrapeError(f"the benchmark's batch failed: {summary['failed']}")
            own = sum(t["seconds"] for t in summary["tasks"])
            runs = summary["tasks"]
            first, last = min(t["started"] for t in runs), max(t["started"] + t["seconds"] for t in runs)
            busy = last - first  # from the first task's start to the last one's end
            results["runs"][str(workers)] = {
                "tasks": len(runs), "frames": shots * FRAMES, "wall_s": round(wall, 2), "batch_s": round(busy, 2),
                "cluster_start_stop_s": round(wall - summary["seconds"], 2), "tasks_per_s": round(len(runs) / busy, 2),
                "frames_per_s": round(shots * FRAMES / busy, 2), "task_work_s": round(own, 2),
                "mean_task_ms": round(1e3 * own / len(runs), 1),
                "overhead_per_task_ms": round(1e3 * (busy * workers - own) / len(runs), 1),
                "overhead_share": round((busy * workers - own) / (busy * workers), 3)}
            if workers == 2 and picture:
                _gantt(runs, summary, picture)
        one, two = results["runs"]["1"], results["runs"]["2"]
        results["speedup_2_over_1"] = round(one["batch_s"] / two["batch_s"], 2)
        # A process per task, as OpenJD and Flamenco run them: a task already done costs only that.
        done = farm_plan.make_plan(farm_shots.load(folder / "w2.toml")).tasks[1].id
        times = []
        for _ in range(3):
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "drape", "batch", str(folder / "w2.toml"), "--task", done], check=True,
                           capture_output=True)
            times.append(time.perf_counter() - t)
        results["process_per_task_overhead_ms"] = round(1e3 * min(times), 1)
        results["process_overhead_vs_mean_task"] = round(min(times) / (two["mean_task_ms"] / 1e3), 2)
    return results


def _gantt(runs: list, summary: dict, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t0 = min(t["started"] for t in runs)
    workers = sorted({t["worker"] for t in runs})
    fig, ax = plt.subplots(figsize=(9, 2.2), dpi=110)
    for t in runs:
        row = workers.index(t["worker"])
        colour = "#d9822b" if t["id"].startswith("bake:") else "#4a7bb7"
        ax.barh(row, t["seconds"], left=t["started"] - t0, height=0.6, color=colour, edgecolor="white", linewidth=0.4)
    ax.set_yticks(range(len(workers)), [f"worker {k + 1}" for k in range(len(workers))])
    ax.set_xlabel("seconds since the first task started")
    bake_ms = 1e3 * max(t["seconds"] for t in runs if t["id"].startswith("bake:"))
    ax.set_title(f"drape batch: {len(runs)} tasks on 2 Dask workers; blue: render chunks of {CHUNK} frames, "
                 f"orange: bakes (at most {bake_ms:.0f} ms, so slivers)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
