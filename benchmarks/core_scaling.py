"""Core rollout throughput by thread count, for whichever build of drape._core is imported.

Used to measure what -march and threading buy (docs/benchmarks.md):
    PYTHONPATH=<dir holding a drape package built with DRAPE_ARCH=...> .venv/bin/python benchmarks/core_scaling.py
"""
import json
import platform

import numpy as np
import torch

from drape import _core
from drape.bench import _best_time, _features
from drape.models.dynamics import LatentDynamics

FRAMES = 2000

torch.manual_seed(0)
core = LatentDynamics().init_at_rest().round_weights_to_bfloat16().to_core()
features = _features(FRAMES)
result = {"module": _core.__file__, "core_march": _core.BUILD_ARCH, "cpu": platform.machine(), "frames": FRAMES, "steps_per_s": {}}
for batch in (1, 16):
    z0 = np.zeros((batch, 128), np.float32)
    for threads in (1, 2):
        seconds = _best_time(lambda: _core.rollout(core, features, z0, threads=threads), 5)
        result["steps_per_s"][f"batch_{batch}_threads_{threads}"] = round(FRAMES / seconds)
print(json.dumps(result, indent=2))
