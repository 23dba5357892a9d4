"""Open Job Description job templates for a plan (jobtemplate-2023-09; `openjd run` from
openjd-cli runs them, AWS Deadline Cloud and other OpenJD farms take them). One job per shot
list; per shot a bake step (a task per variant), a render step (a task per chunk of frames)
that depends on it and, when the shot asks for one, an animate step after that. Every task runs `python -m drape batch SHOTS --task ID`, so the farm does
exactly what `drape batch` does."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from .. import _core
from ..atomic import replacing
from .plan import Plan

SPEC = "jobtemplate-2023-09"
MAX_TASKS = 1024  # the most values a task parameter's range may list (the 2023-09 spec)


def job_template(plan: Plan) -> dict:
    listing = plan.listing
    steps = []
    for shot in listing.shots:
        names = {}  # kind -> its steps' names (a step holds at most MAX_TASKS tasks)
        for kind, after in (("bake", None), ("render", "bake"), ("animate", "render")):
            ids = [t.id for t in plan.tasks if t.shot.name == shot.name and t.kind == kind]
            for part, first in enumerate(range(0, len(ids), MAX_TASKS)):
                name = f"{kind}-{shot.name}" + (f"-{part + 1}" if part else "")
                names.setdefault(kind, []).append(name)
                step = {"name": name,
                        "parameterSpace": {"taskParameterDefinitions": [
                            {"name": "Task", "type": "STRING", "range": ids[first:first + MAX_TASKS]}]},
                        "script": {"actions": {"onRun": {
                            "command": "{{Param.Python}}",
                            "args": ["-m", "drape", "batch", "{{Param.Shots}}", "--task", "{{Task.Param.Task}}"]}}}}
                if after:
                    step["dependencies"] = [{"dependsOn": n} for n in names[after]]
                steps.append(step)
    return {
        "specificationVersion": SPEC,
        "name": f"Drape batch {listing.path.name}",
        "description": f"Bakes and renders the shots of {listing.path} into {listing.out} (python -m drape batch)",
        "parameterDefinitions": [
            {"name": "Shots", "type": "PATH", "objectType": "FILE", "dataFlow": "IN",
             "description": "the shot list (TOML or JSON)"},
            {"name": "Python", "type": "STRING", "default": "python3",
             "description": "a Python that can import drape (the .venv's)"},
        ],
        "steps": steps,
    }


def write(plan: Plan, folder, python: str | None = None) -> tuple[Path, Path]:
    """Writes FOLDER/<stem>.job.json, the template, and FOLDER/<stem>.params.json, its job
    parameters here (this shot list, this Python), as `openjd run -p file://...` reads them;
    returns both paths. (A template's default path may not leave the template's folder, so the
    shot list is a parameter.)"""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    stem = plan.listing.path.stem
    template, params = folder / f"{stem}.job.json", folder / f"{stem}.params.json"
    job = job_template(plan)
    _check(job)
    with replacing(template) as partial:
        partial.write_text(json.dumps(job, indent=1) + "\n")
    with replacing(params) as partial:
        partial.write_text(json.dumps({"Shots": str(plan.listing.path), "Python": python or sys.executable},
                                      indent=1) + "\n")
    return template, params


def _check(job: dict) -> None:
    """Refuses a template that OpenJD's own model (openjd-model) would not take."""
    try:
        from openjd.model import DecodeValidationError, decode_job_template
    except ImportError:  # openjd-model is in Drape's .venv; elsewhere the farm checks it
        return
    try:
        decode_job_template(template=job)
    except DecodeValidationError as e:
        raise _core.DrapeError(f"the Open Job Description template is not valid: {str(e).splitlines()[0]}") from None
