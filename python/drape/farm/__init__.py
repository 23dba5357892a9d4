"""Batch baking and rendering on farm engines: a shot list (shots.py) becomes a task graph
(plan.py) whose tasks (tasks.py) any engine runs by id: Dask (dask_engine.py), Open Job
Description templates (openjd.py) and Flamenco's job type (flamenco.py)."""
