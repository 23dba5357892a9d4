"""The add-on zip's compiled core runs on CPUs below the one it was built on, and takes the best
kernels each one has.

Debian's qemu-user runs the zip's module as a Haswell would (AVX2 and FMA, no AVX-512) and as a
Nehalem would (x86-64-v2: SSE4.2, no AVX), answering CPUID as that CPU does; an instruction the
emulated CPU lacks stops the process with SIGILL. So a developer on an AMX machine proves here
that the zip runs on an artist's AVX2 desktop. The rollout and a render must give the numbers
the same path gives natively.
"""
import json
import platform
import shutil
import signal
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest

import drape

from conftest import ROOT

pytestmark = pytest.mark.skipif(platform.machine() != "x86_64", reason="x86-64 CPU models are emulated")

ZIP = ROOT / "build" / "drape-blender.zip"
QEMU = shutil.which("qemu-x86_64")

# Run inside the emulated CPU: the system report, a rollout of the example model and a render.
SCRIPT = textwrap.dedent("""
    import json, sys
    import numpy as np
    import drape
    from drape import _core
    out = sys.argv[1]
    model = drape.load(sys.argv[2])
    features = np.random.default_rng(0).standard_normal((24, 96)).astype(np.float32)
    z = np.random.default_rng(1).standard_normal((5, 128)).astype(np.float32)
    one = model.dynamics.rollout(features=features)
    many = model.dynamics.rollout(features=features, init=z)
    rng = np.random.default_rng(2)
    n = 300
    image = _core.render_gaussians(
        (rng.standard_normal((n, 3)) * 0.6).astype(np.float32), rng.standard_normal((n, 4)).astype(np.float32),
        (0.02 + 0.1 * rng.random((n, 3))).astype(np.float32), rng.random(n).astype(np.float32),
        (rng.standard_normal((n, 4, 3)) * 0.5).astype(np.float32), near=0.01, background=(0.1, 0.2, 0.3),
        antialiased=False, occluder_depth=None, threads=2, memory_limit=1 << 30,
        K=np.array([[100.0, 0, 60], [0, 100.0, 45], [0, 0, 1]]),
        world_to_camera=np.array([[1.0, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 4], [0, 0, 0, 1]]), width=120, height=90)
    # The shipped avatar's decoder (its elementwise loops are dispatched too), one frame.
    config = json.loads(drape.load(sys.argv[3]).gaussians.model.config_json)
    decoder = _core.AvatarDecoder(drape.load(sys.argv[3]).gaussians.model)
    pose = (np.random.default_rng(3).standard_normal(6 * config["joints"]) * 0.3).astype(np.float32)
    maps = decoder.run(pose, np.zeros(config["latent_dim"], np.float32), threads=2, stages=False)["maps"]
    np.savez(out + ".npz", one=one.z, many=many.z, rgb=image["rgb"], alpha=image["alpha"], maps=maps)
    with open(out + ".json", "w") as f:
        json.dump(_core.system(), f)
""")


@pytest.fixture(scope="module")
def unpacked(tmp_path_factory):
    if not ZIP.exists():
        pytest.skip("the add-on zip is made by make build")
    assert QEMU, "qemu-x86_64 is missing: make installs Debian's qemu-user"
    where = tmp_path_factory.mktemp("zip")
    zipfile.ZipFile(ZIP).extractall(where)
    (where / "emulated.py").write_text(SCRIPT)
    return where


def emulate(unpacked, cpu: str, *args: str) -> subprocess.CompletedProcess:
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(unpacked / "drape_blender"), **openblas_as(cpu)}
    return subprocess.run([QEMU, "-cpu", cpu, sys.executable, *args], capture_output=True, text=True, env=env,
                          timeout=600)


def openblas_as(cpu: str) -> dict:
    """OpenBLAS picks its kernels and blocking from the CPU it finds: a comparison of Drape's
    paths must not also compare OpenBLAS's Haswell kernels with, say, its Zen ones."""
    return {"OPENBLAS_CORETYPE": cpu}


# Machine code that runs one instruction and returns.
RUN_CODE = textwrap.dedent("""
    import ctypes, mmap, sys
    page = mmap.mmap(-1, 4096, prot=mmap.PROT_READ | mmap.PROT_WRITE | mmap.PROT_EXEC)
    page.write(bytes.fromhex(sys.argv[1]))
    ctypes.CFUNCTYPE(None)(ctypes.addressof(ctypes.c_char.from_buffer(page)))()
    print("ran")
""")
VPXORD_ZMM = "62f1fd48efc0c3"  # vpxord zmm0, zmm0, zmm0; ret (AVX-512)
VFMADD_YMM = "c4e27db8c0c3"    # vfmadd231ps ymm0, ymm0, ymm0; ret (FMA on ymm: x86-64-v3)


@pytest.mark.parametrize("cpu, code, runs", [("Haswell", VPXORD_ZMM, False), ("Nehalem", VFMADD_YMM, False),
                                             ("Haswell", VFMADD_YMM, True)])
def test_the_emulated_cpu_runs_only_its_own_instructions(unpacked, cpu, code, runs):
    r = emulate(unpacked, cpu, "-c", RUN_CODE, code)
    if runs:
        assert r.returncode == 0 and "ran" in r.stdout, r.stderr[-500:]
    else:
        assert r.returncode == -signal.SIGILL and "ran" not in r.stdout, (r.returncode, r.stderr[-500:])


@pytest.mark.parametrize("cpu, path", [("Haswell", "avx2"), ("Nehalem", "portable")])
def test_the_zip_runs_on_an_older_cpu_with_its_best_path(unpacked, example_path, cpu, path, tmp_path):
    if path not in drape._core.system()["cpu_paths"]:
        pytest.skip(f"this CPU has no {path} path to compare with")
    out = tmp_path / cpu
    avatar = str(ROOT / "examples" / "drape-avatar.glb")
    r = emulate(unpacked, cpu, str(unpacked / "emulated.py"), str(out), str(example_path), avatar)
    assert r.returncode == 0, r.stderr[-2000:]
    system = json.loads(out.with_suffix(".json").read_text())
    assert system["cpu_path"] == path and system["build_arch"] == "x86-64-v2"
    assert set(system["kernels"].values()) == {path}
    emulated = np.load(out.with_suffix(".npz"))
    # The same module on this CPU, forced to the same path.
    native_out = tmp_path / "native"
    subprocess.run([sys.executable, str(unpacked / "emulated.py"), str(native_out), str(example_path), avatar], check=True,
                   env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(unpacked / "drape_blender"), "DRAPE_ISA": path,
                        **openblas_as(cpu)})
    native = np.load(native_out.with_suffix(".npz"))
    for name in ("one", "many", "rgb", "alpha", "maps"):
        if cpu == "Haswell":
            np.testing.assert_array_equal(emulated[name], native[name], err_msg=name)
        else:  # glibc's libm takes its SSE2 versions there (logf in the blend's reach), FMA ones here
            np.testing.assert_allclose(emulated[name], native[name], rtol=1e-5, atol=1e-6, err_msg=name)
    assert np.abs(emulated["one"]).max() > 0 and emulated["alpha"].max() > 0.3 and np.abs(emulated["maps"]).max() > 0
