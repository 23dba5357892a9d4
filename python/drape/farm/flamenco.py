"""Flamenco, Blender's farm manager: its job type for Drape (drape_batch.js, shipped in the
package and so in the add-on) and the body of a job submission that carries the plan."""
from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

from ..atomic import replacing
from .plan import Plan

JOB_TYPE_SCRIPT = Path(__file__).with_name("drape_batch.js")
JOB_TYPE = "drape-batch"  # Flamenco names a job type after its file, '_' as '-'


def write_job_type(folder) -> Path:
    """Copies the job type into a Flamenco Manager's scripts folder; returns its path there."""
    folder = Path(folder)
    if not folder.is_dir():
        raise NotADirectoryError(f"{folder}: no such folder (the 'scripts' folder beside flamenco-manager)")
    path = folder / JOB_TYPE_SCRIPT.name
    with replacing(path) as partial:
        shutil.copyfile(JOB_TYPE_SCRIPT, partial)
    return path


def job(plan: Plan, python: str | None = None, priority: int = 50) -> dict:
    """A job as Flamenco's API takes it (POST /api/v3/jobs)."""
    return {"name": f"Drape batch {plan.listing.path.name}", "type": JOB_TYPE, "priority": priority,
            "submitter_platform": {"win32": "windows", "darwin": "darwin"}.get(sys.platform, "linux"),
            "settings": {"shots": str(plan.listing.path), "python": python or sys.executable,
                         "plan": json.dumps(plan.to_json())},
            "metadata": {"drape.shots": str(plan.listing.path)}}


def write_job(plan: Plan, path, python: str | None = None) -> Path:
    path = Path(path)
    with replacing(path) as partial:
        partial.write_text(json.dumps(job(plan, python), indent=1) + "\n")
    return path
