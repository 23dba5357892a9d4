"""python3 -m drape: outputs, and one clear line on every error."""
import subprocess
import sys

import numpy as np
import pytest

from conftest import MOCAP


def drape_cli(*args):
    return subprocess.run([sys.executable, "-m", "drape", *map(str, args)], capture_output=True, text=True, timeout=300)


def test_info_says_untrained(example_path):
    r = drape_cli("info", example_path)
    assert r.returncode == 0, r.stderr
    assert "UNTRAINED" in r.stdout and "353 -> 256 -> 256 -> 256 -> 256 -> 128" in r.stdout
    assert "rig              21 joints; body (" in r.stdout


def test_rollout_writes_the_latents(example_path, tmp_path):
    out = tmp_path / "z.npy"
    r = drape_cli("rollout", example_path, MOCAP[-1], "--out", out, "--stiffness", "2", "--init", "seed:2")
    assert r.returncode == 0, r.stderr
    z = np.load(out)
    assert z.shape[1] == 128 and np.isfinite(z).all()
    npz = tmp_path / "z.npz"
    assert drape_cli("rollout", example_path, MOCAP[-1], "--out", npz).returncode == 0
    assert set(np.load(npz).files) == {"z", "v", "frame_rate"}


def test_rollout_matches_the_python_api(example, example_path, tmp_path):
    import drape
    out = tmp_path / "z.npy"
    assert drape_cli("rollout", example_path, MOCAP[0], "--out", out, "--damping", "0.5").returncode == 0
    expected = example.dynamics.rollout(drape.read_bvh(MOCAP[0]), damping=0.5).z
    np.testing.assert_array_equal(np.load(out), expected)


def test_bake_without_blender(example, example_path, tmp_path):
    import drape
    out = tmp_path / "latents.npz"
    r = drape_cli("bake", example_path, MOCAP[1], "--out", out, "--pose-response", "2")
    assert r.returncode == 0, r.stderr
    assert "UNTRAINED" in r.stdout
    baked = np.load(out)
    expected = example.dynamics.rollout(drape.read_bvh(MOCAP[1]), pose_response=2.0)
    np.testing.assert_array_equal(baked["z"], expected.z)
    np.testing.assert_array_equal(baked["v"], expected.v)


@pytest.mark.parametrize("make_args, message", [
    (lambda d, ex: ["info", d / "missing.glb"], "no such file"),
    (lambda d, ex: ["info", (d / "junk.glb").write_text("junk") and d / "junk.glb"], "not a glTF binary"),
    (lambda d, ex: ["rollout", ex, d / "missing.bvh", "--out", d / "z.npy"], "no such file"),
    (lambda d, ex: ["rollout", ex, (d / "bad.bvh").write_text("HIERARCHY\nROOT x {") and d / "bad.bvh", "--out",
                    d / "z.npy"], "bad.bvh"),
    (lambda d, ex: ["rollout", ex, MOCAP[0], "--out", d / "z.npy", "--init", "bank:3"], "bank has 0 rows"),
    (lambda d, ex: ["rollout", ex, MOCAP[0], "--out", d / "z.npy", "--groups", "quaternius"], "is empty"),
    (lambda d, ex: ["rollout", ex, MOCAP[0], "--out", d / "z.txt"], "give a file ending in .npy or .npz"),
    (lambda d, ex: ["rollout", ex, MOCAP[0], "--out", f"{d}/"], "give a file ending in .npy or .npz"),
    (lambda d, ex: ["rollout", ex, MOCAP[0], "--out", d / "missing" / "z.npz"], "no such folder"),
    (lambda d, ex: ["train-avatar", d, "--out", d / "avatar.gltf"], "give a file ending in .glb"),
    (lambda d, ex: ["evaluate-avatar", ex, d, "--out", d / "missing" / "report.md"], "no such folder"),
])
def test_errors_are_one_line_without_a_traceback(tmp_path, example_path, make_args, message):
    r = drape_cli(*make_args(tmp_path, example_path))
    assert r.returncode != 0
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], r.stderr
    assert not (tmp_path / "z.npy").exists() and not (tmp_path / "missing").exists()
    assert not list(tmp_path.glob("z.txt*"))


def test_the_console_script_is_the_cli(example_path):
    """make installs .venv/bin/drape (the README's commands use it)."""
    from conftest import ROOT
    r = subprocess.run([str(ROOT / ".venv" / "bin" / "drape"), "info", str(example_path)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0 and "UNTRAINED" in r.stdout, r.stderr


def test_a_negative_gain_is_refused(example_path, tmp_path):
    r = drape_cli("rollout", example_path, MOCAP[0], "--out", tmp_path / "z.npy", "--stiffness", "-1")
    assert r.returncode == 2 and "gain must be" in r.stderr and "Traceback" not in r.stderr


def test_corrupt_model_is_rejected_and_names_the_problem(example_path, tmp_path):
    data = bytearray(example_path.read_bytes())
    data[len(data) // 2] ^= 0x10
    bad = tmp_path / "corrupt.glb"
    bad.write_bytes(bytes(data))
    r = drape_cli("info", bad)
    assert r.returncode == 1 and "checksum mismatch" in r.stderr


def test_bench_prints_json():
    import json
    r = drape_cli("bench", "dynamics", "--quick", "--frames", "40")
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["cpp"]["batch_1"]["steps_per_s"] > 0
    ran = result["system"]["cpu_paths"]  # every path this CPU has, timed
    assert ran[0] == "portable" and ran[-1] == result["system"]["cpu_path"]
    assert sorted(result["cpp_by_path"]) == sorted(ran) and sorted(result["ratio"]) == sorted(ran)
    assert all(r["batch_16"]["cpp_over_best_pytorch"] > 0 for r in result["ratio"].values())
    hw = result["hardware"]
    assert hw["gemm_peak_gflops"] > 0 and hw["read_gb_per_s_one_core"] > 0
    assert hw["step_flops_per_row"] == 2 * 4 * (353 * 256 + 3 * 256 * 256 + 256 * 128)
    assert result["system"]["active_path"] == result["cpp"]["batch_1"]["path"]


def test_bench_decoder_prints_json():
    import json
    from conftest import ROOT
    r = drape_cli("bench", "decoder", "--quick", "--avatar", ROOT / "examples" / "drape-avatar.glb")
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["gemm_peak"]["gflops"] > 0 and result["small"]["core"]["seconds"] > 0
    assert result["small"]["speedup_over_best_pytorch"] > 0 and result["frame"]["frame_s"] > 0


def test_demo_writes_latents_a_plot_and_a_baked_blend(tmp_path, example_path):
    from conftest import ROOT
    if not (ROOT / "build" / "drape-blender.zip").exists():
        pytest.skip("the add-on zip is made by make build")
    r = drape_cli("demo", "--model", example_path, "--out", tmp_path)
    assert r.returncode == 0, r.stderr
    for name in ("latents.npz", "latents.png", "drape-demo.blend", "blender-shot.gif", "blender-shot.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert "UNTRAINED" in r.stdout
    import shutil
    if shutil.which("blender") is None:
        return
    # Saved by Debian's Blender 3.4, so 3.4 and every later Blender open it; F12 there shows the shot.
    blend = tmp_path / "drape-demo.blend"
    assert blend.read_bytes()[:12] == b"BLENDER-v304" and "opens in Blender 3.4 and later" in r.stdout
    import os
    from test_addon import profile_env
    env = profile_env(tmp_path / "profile")
    zip_path = ROOT / "build" / "drape-blender.zip"
    subprocess.run(["blender", "-b", "--factory-startup", "--python-expr",
                    f"import bpy; bpy.ops.preferences.addon_install(filepath={str(zip_path)!r})"],
                   check=True, capture_output=True, env=env, timeout=300)
    f12 = subprocess.run(["blender", "-b", str(blend), "--addons", "drape_blender", "--python-exit-code", "1",
                          "--render-output", str(tmp_path / "f12_"), "-f", "100"],
                         capture_output=True, text=True, env=env, timeout=600)
    assert f12.returncode == 0, (f12.stdout + f12.stderr)[-3000:]
    from PIL import Image
    with Image.open(tmp_path / "f12_0100.png") as im:
        shot = np.asarray(im.convert("RGB"), dtype=np.float32) / 255
    with Image.open(tmp_path / "shot" / "frame_0100.png") as im:  # the bpy module's frame of the demo
        demo = np.asarray(im.convert("RGB"), dtype=np.float32) / 255
    assert shot.shape == demo.shape and shot.std() > 0.05
    assert np.abs(shot - demo).mean() < 0.05, np.abs(shot - demo).mean()


def test_info_system_names_the_cpu_and_the_path_of_each_kernel():
    import os
    import re
    r = drape_cli("info", "--system")
    assert r.returncode == 0, r.stderr
    assert "cpu " in r.stdout and "in use:" in r.stdout and "splat blending" in r.stdout
    lowered = subprocess.run([sys.executable, "-m", "drape", "info", "--system"], capture_output=True, text=True,
                             timeout=300, env=dict(os.environ, DRAPE_ISA="portable"))
    assert lowered.returncode == 0 and "in use: portable" in lowered.stdout, lowered.stderr
    assert re.search(r"splat blending\s+portable", lowered.stdout), lowered.stdout
    bad = subprocess.run([sys.executable, "-m", "drape", "info", "--system"], capture_output=True, text=True,
                         timeout=300, env=dict(os.environ, DRAPE_ISA="sse9"))
    assert bad.returncode == 1 and bad.stderr.strip().splitlines() == [
        "drape: error: instruction-set path 'sse9' is none of portable, avx2, avx512, amx"], bad.stderr


def test_the_readmes_command_line_section_runs_as_written(tmp_path):
    """Every command of the README's "Command line" block but the benchmarks (test_bench_* run
    those quickly), pasted from the repository root; the bake's output goes to a temporary folder."""
    import re
    from conftest import ROOT
    text = (ROOT / "README.md").read_text()
    block = re.findall(r"```sh\n(.*?)```", text.split("## Command line\n", 1)[1], re.S)[0]
    commands = [c.split("  #")[0].strip() for c in block.replace("\\\n", " ").splitlines() if c.strip()]
    quick = [c for c in commands if " bench " not in c]
    assert len(quick) == 4, commands
    for command in quick:
        r = subprocess.run(command.replace("--out latents.npz", f"--out {tmp_path / 'latents.npz'}"), shell=True,
                           cwd=ROOT, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, (command, r.stderr)
    assert (tmp_path / "latents.npz").exists()
