"""Runs a plan on Dask distributed: a scheduler given by address, or a local cluster of worker
processes. Bakes go out first; a shot's render chunks are submitted as soon as its bake is done.
A task that fails is tried again, on another worker when there is one, up to `retries` times;
a worker that dies mid-task is replaced by Dask and its task run again elsewhere. Every worker
must see the shot list and its out folder at the same paths (a farm's shared storage)."""
from __future__ import annotations

import os
import time

from .. import _core
from .plan import Plan, plan_for_task
from .shots import load

STRANDED_CHECK_S = 5.0  # how often the driver looks for retries whose workers have all gone


def execute(shots_path: str, task_id: str, threads: int) -> dict:
    """What a worker runs: the task by id from the shot list as the worker reads it. Failures
    come back as values, so the driver knows which worker failed."""
    from distributed import get_worker

    from . import tasks
    worker = get_worker().address
    try:
        return {**tasks.run(*plan_for_task(load(shots_path), task_id), threads), "worker": worker}
    except _core.DrapeError as e:
        return {"id": task_id, "status": "failed", "error": str(e), "worker": worker}
    except Exception as e:  # a bug, or what the worker's machine lacks: still this worker's failure
        return {"id": task_id, "status": "failed", "error": f"{task_id}: {type(e).__name__}: {e}", "worker": worker}


def run(plan: Plan, scheduler: str | None = None, workers: int = 2, retries: int = 2, progress=print) -> dict:
    """Runs every task of the plan; returns {"done", "skipped", "failed": {id: message},
    "failed_on": {id: [worker of each try]}, "retried", "seconds", "tasks": [results]}."""
    from distributed import Client, LocalCluster

    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        # Each task's core threads: the cores shared out among the local workers.
        threads = max(1, (os.cpu_count() or 1) // workers)
    else:
        cluster, threads = None, 0  # a farm machine's worker uses all its cores
    try:
        try:
            client = Client(cluster or scheduler)
        except ValueError as e:  # an address Dask cannot parse
            raise _core.DrapeError(f"--scheduler {scheduler}: {e} (give tcp://HOST:PORT)") from None
        with client:
            return _Batch(plan, client, threads, retries, progress).run()
    finally:
        if cluster is not None:
            cluster.close()


class _Batch:
    """The driver's state: which tasks wait for which, how often each was tried and where."""

    def __init__(self, plan: Plan, client, threads: int, retries: int, progress):
        self.plan, self.client, self.threads, self.retries, self.progress = plan, client, threads, retries, progress
        self.waiting = {t.id: set(t.after) for t in plan.tasks}
        self.attempts, self.failed_on, self.running = {}, {}, set()
        self.restricted = {}  # future key -> the workers a retry was held to
        self.submissions = 0
        self.summary = {"done": 0, "skipped": 0, "failed": {}, "failed_on": {}, "retried": 0, "tasks": []}
        self.finished, self.started = 0, time.perf_counter()

    def run(self) -> dict:
        from distributed import wait

        for task_id, deps in list(self.waiting.items()):
            if not deps:
                self.submit(task_id)
        while self.running:
            try:
                done, _ = wait(list(self.running), timeout=STRANDED_CHECK_S, return_when="FIRST_COMPLETED")
            except TimeoutError:
                self.free_stranded()
                continue
            for future in done:
                self.running.discard(future)
                try:
                    result = future.result()
                except Exception as e:  # the worker died every time Dask tried (KilledWorker), or Dask failed
                    result = {"id": future.key.rsplit("#", 1)[0], "status": "failed",
                              "error": f"{type(e).__name__}: {e}", "worker": None}
                future.release()  # its result is read: nothing to recompute if its worker dies later
                self.handle(result)
        self.summary["seconds"] = round(time.perf_counter() - self.started, 3)
        return self.summary

    def submit(self, task_id: str, anywhere: bool = False) -> None:
        """Sends the task out; a retry goes only to workers it has not failed on, when any is left."""
        if not anywhere:
            self.attempts[task_id] = self.attempts.get(task_id, 0) + 1
        everyone = list(self.client.scheduler_info()["workers"])
        others = [w for w in everyone if w not in self.failed_on.get(task_id, ())]
        placement = {"workers": others} if others and task_id in self.failed_on and not anywhere else {}
        self.submissions += 1
        future = self.client.submit(execute, str(self.plan.listing.path), task_id, self.threads,
                                    key=f"{task_id}#{self.submissions}", pure=False, **placement)
        if placement:
            self.restricted[future.key] = set(others)
        self.running.add(future)

    def free_stranded(self) -> None:
        """A retry held to workers that have all left (a restarted worker comes back under a new
        address) would wait for ever: it is sent again to any worker."""
        alive = set(self.client.scheduler_info()["workers"])
        for future in list(self.running):
            held = self.restricted.get(future.key)
            if held is not None and held.isdisjoint(alive) and not future.done():
                future.cancel()
                self.running.discard(future)
                self.submit(future.key.rsplit("#", 1)[0], anywhere=True)

    def cancel_after(self, task_id: str) -> None:
        """What waits on a failed task, directly or through others, cannot run: it fails too."""
        later = [t.id for t in self.plan.tasks if task_id in t.after and t.id in self.waiting]
        for other in later:
            del self.waiting[other]
            self.summary["failed"][other] = f"{other}: not run, {task_id} failed"
            self.finished += 1
        for other in later:
            self.cancel_after(other)

    def handle(self, result: dict) -> None:
        task_id, summary = result["id"], self.summary
        if result["status"] == "failed":
            self.failed_on.setdefault(task_id, []).append(result["worker"])
        if result["status"] == "failed" and self.attempts[task_id] <= self.retries:
            summary["retried"] += 1
            self.progress(f"retrying {task_id} ({result['error']})")
            self.submit(task_id)
            return
        self.finished += 1
        self.waiting.pop(task_id, None)
        summary["tasks"].append(result)
        if result["status"] == "failed":
            summary["failed"][task_id] = result["error"]
            summary["failed_on"][task_id] = self.failed_on[task_id]
            self.cancel_after(task_id)
        else:
            summary[result["status"]] += 1
            for later, deps in list(self.waiting.items()):
                if task_id in deps:
                    deps.discard(task_id)
                    if not deps:
                        self.submit(later)
        total = len(self.plan.tasks)
        eta = (time.perf_counter() - self.started) / self.finished * (total - self.finished)
        self.progress(f"{_bar(self.finished, total)} {self.finished}/{total} tasks ({summary['skipped']} skipped, "
                      f"{len(summary['failed'])} failed), ETA {eta:.0f} s  {task_id}: {result['status']}"
                      + (f" ({result['note']})" if result.get("note") else ""))


def _bar(done: int, total: int, width: int = 20) -> str:
    filled = int(width * done / max(1, total))
    return "[" + "#" * filled + "-" * (width - filled) + "]"
