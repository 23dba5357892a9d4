import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "data"
MOCAP = sorted((SHARED / "mocap").glob("cmu_*.bvh"))
RIGS = sorted((SHARED / "rigs").glob("*.glb"))
EXAMPLE = ROOT / "examples" / "drape-example.glb"


@pytest.fixture(scope="session")
def example_path() -> Path:
    if not EXAMPLE.exists():
        from drape.example_model import make_example_model
        make_example_model(EXAMPLE)
    return EXAMPLE


@pytest.fixture(scope="session")
def example(example_path):
    import drape
    return drape.load(example_path)


@pytest.fixture
def default_bvh(tmp_path) -> Path:
    import drape
    from drape import procedural
    path = tmp_path / "walk.bvh"
    drape.write_bvh(path, procedural.walk_turn_stop())
    return path


PATHS = ["portable", "avx2", "avx512", "amx"]


@pytest.fixture(params=PATHS)
def isa(request):
    """Each instruction-set path of the core's kernels that this CPU can run, forced as DRAPE_ISA
    would force it (the others are skipped, and say so)."""
    import drape
    if request.param not in drape._core.system()["cpu_paths"]:
        pytest.skip(f"this CPU has no {request.param}")
    before = drape._core.force_isa(request.param)
    yield request.param
    drape._core.force_isa(before)


def pytest_report_header(config):
    return f"shared data: {SHARED} ({len(MOCAP)} clips, {len(RIGS)} rigs)"
