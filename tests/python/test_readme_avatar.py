"""The README's Gaussian-avatar commands, pasted as written (from the repository root). The
capture and training ones take minutes at their sizes; test_avatar_training.py runs the same
commands on a tiny capture."""
import re
import shlex
import subprocess

import pytest

from conftest import ROOT


def _commands(section: str) -> list:
    text = (ROOT / "README.md").read_text()
    body = text.split(f"## {section}\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```sh\n(.*?)```", body, re.S)
    return [c.strip() for b in blocks for c in b.replace("\\\n", " ").splitlines() if c.strip()]


def test_the_section_shows_the_commands():
    names = [shlex.split(c)[3] for c in _commands("The Gaussian avatar")]
    assert names == ["info", "render", "capture", "train-avatar", "evaluate-avatar"]


@pytest.mark.parametrize("which", ["info", "render"])
def test_the_quick_commands_run_as_written(which, tmp_path):
    command = next(c for c in _commands("The Gaussian avatar") if shlex.split(c)[3] == which)
    r = subprocess.run(command.replace("build/render", str(tmp_path / "render")), shell=True, cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    if which == "info":
        assert "gaussians        11434" in r.stdout and "trained" in r.stdout
        assert "latents          garment_shape: 128 PCA components" in r.stdout
    else:
        assert (tmp_path / "render" / "walk.gif").stat().st_size > 10000
        assert len(list((tmp_path / "render").glob("frame_*.png"))) > 30
