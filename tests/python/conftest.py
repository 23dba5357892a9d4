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


def pytest_report_header(config):
    return f"shared data: {SHARED} ({len(MOCAP)} clips, {len(RIGS)} rigs)"
