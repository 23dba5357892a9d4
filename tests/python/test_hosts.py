"""The same compiled module loads and computes in Debian's Blender 3.4 and in the bpy module."""
import shutil
import subprocess
import sys

import pytest

from conftest import EXAMPLE, MOCAP, ROOT

# Reads a CMU clip, rolls the example model out, prints the host and a checksum of the result.
SCRIPT = f"""
import sys
sys.path.insert(0, {str(ROOT / 'python')!r})
import drape
model = drape.load({str(EXAMPLE)!r})
z = model.dynamics.rollout(drape.read_bvh({str(MOCAP[0])!r})).z
print("DRAPE-OK", sys.version.split()[0], z.shape[0], float(abs(z).sum()))
"""


def result_line(output):
    lines = [l for l in output.splitlines() if l.startswith("DRAPE-OK")]
    assert lines, output[-2000:]
    return lines[0].split()


@pytest.fixture(scope="module")
def venv_result(example_path):
    return result_line(subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True).stdout)


@pytest.mark.skipif(shutil.which("blender") is None, reason="Debian's blender is installed by make")
def test_loads_in_debian_blender(venv_result):
    r = subprocess.run(["blender", "-b", "--factory-startup", "--python-expr", SCRIPT], capture_output=True,
                       text=True, timeout=300)
    out = result_line(r.stdout)
    assert out[1].startswith("3.11")
    assert out[2:] == venv_result[2:]


def test_loads_beside_the_bpy_module(venv_result):
    code = "import bpy\nprint('BLENDER', bpy.app.version_string)\n" + SCRIPT
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert "BLENDER 5." in r.stdout or "BLENDER 4." in r.stdout, r.stdout + r.stderr
    assert result_line(r.stdout)[2:] == venv_result[2:]
