"""`python3 -m drape batch SHOTS`: print the plan, write engine templates, run one task, or run
the whole batch on Dask. Exits 1 when any shot or task failed (after the others ran)."""
from __future__ import annotations

import json
import sys

from .. import _core
from . import tasks
from .plan import describe, make_plan, plan_for_task
from .shots import load


def add_parser(sub) -> None:
    p = sub.add_parser("batch", help="bake and render a shot list: on Dask (a local cluster by default), or as "
                                     "Open Job Description / Flamenco jobs (docs/farm.md)")
    p.add_argument("shots", help="shot list (.toml or .json)")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--plan", action="store_true", help="print the task graph (and which tasks are done)")
    what.add_argument("--openjd", metavar="DIR", help="write an Open Job Description job template into DIR")
    what.add_argument("--flamenco-job", metavar="FILE",
                      help="write the body of a Flamenco job submission (job type drape-batch) to FILE")
    what.add_argument("--task", metavar="ID", help="run one task of the plan (what farm engines call)")
    what.add_argument("--sheet", metavar="FILE", help="draw a contact sheet (.png) of the frames rendered so far")
    p.add_argument("--json", action="store_true", help="with --plan: the plan as JSON")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="a Dask scheduler (tcp://HOST:PORT); default: a local cluster of --workers processes")
    p.add_argument("--workers", type=int, default=2, help="local cluster workers (default 2)")
    p.add_argument("--retries", type=int, default=2, help="tries again of a failed task, on another worker (default 2)")
    p.add_argument("--threads", type=int, default=0, help="with --task: threads (default: all)")


def batch_command(args) -> int:
    if args.workers < 1 or args.retries < 0 or args.threads < 0:
        raise _core.DrapeError("--workers must be at least 1, --retries and --threads 0 or more")
    if args.json and not args.plan:
        raise _core.DrapeError("--json goes with --plan")
    listing = load(args.shots)
    if args.task:  # what an engine runs, once a process: plan only the task's shot
        return _run_task(listing, args.task, args.threads)
    plan = make_plan(listing)
    failed_shots = len(plan.errors)
    if args.plan:
        print(json.dumps(plan.to_json(), indent=1) if args.json else describe(plan, lambda t: tasks.is_done(plan, t)))
        return 1 if failed_shots else 0
    for label, message in plan.errors.items():
        print(f"drape: error: shot {label}: {message}", file=sys.stderr)
    if not plan.tasks:
        raise _core.DrapeError(f"{args.shots}: no shot can run")
    if args.openjd:
        from . import openjd
        template, params = openjd.write(plan, args.openjd)
        print(f"wrote {template} ({len(plan.tasks)} tasks) and its parameters {params}; run a step with\n"
              f"  openjd run {template} -p file://{params} --step STEP --run-dependencies")
        return 1 if failed_shots else 0
    if args.sheet:
        from .sheet import contact_sheet
        if not args.sheet.lower().endswith(".png"):
            raise _core.DrapeError(f"--sheet {args.sheet}: give a .png file")
        print(f"wrote {contact_sheet(plan, args.sheet)}")
        return 1 if failed_shots else 0
    if args.flamenco_job:
        from . import flamenco
        print(f"wrote {flamenco.write_job(plan, args.flamenco_job)} ({len(plan.tasks)} tasks)")
        return 1 if failed_shots else 0
    from . import dask_engine
    interactive = sys.stderr.isatty()
    summary = dask_engine.run(plan, args.scheduler, args.workers, args.retries,
                              progress=lambda line: print(("\r" if interactive else "") + line,
                                                          end="" if interactive else "\n", file=sys.stderr, flush=True))
    if interactive:
        print(file=sys.stderr)
    for task_id, message in summary["failed"].items():
        print(f"drape: error: {message if message.startswith(task_id) else task_id + ': ' + message}", file=sys.stderr)
    print(f"batch {plan.listing.path.name}: {summary['done']} tasks done, {summary['skipped']} skipped (already done), "
          f"{len(summary['failed'])} failed, {summary['retried']} retried, in {summary['seconds']:g} s; "
          f"outputs in {plan.listing.out}")
    return 1 if summary["failed"] or failed_shots else 0


def _run_task(listing, task_id: str, threads: int) -> int:
    result = tasks.run(*plan_for_task(listing, task_id), threads)
    print(f"{result['id']}: {result['status']} in {result['seconds']:g} s" + (f" ({result['note']})" if result["note"] else ""))
    return 0
