"""The Python API over the core: load, read_bvh, pose_features, rollout."""
import threading
import time

import numpy as np
import pytest

import drape
from drape import procedural

from conftest import EXAMPLE, MOCAP


def test_load_reports_untrained(example):
    assert example.trained is False
    assert "UNTRAINED" in example.describe()
    assert example.dynamics.latent_dim == 128
    assert example.dynamics.frame_rate == 30.0


def test_read_bvh_and_features_of_a_cmu_clip():
    motion = drape.read_bvh(MOCAP[0])
    assert motion.rotations.shape == (motion.frames, len(motion.joint_names), 4)
    assert np.allclose(np.linalg.norm(motion.rotations, axis=-1), 1.0)
    f = drape.pose_features(motion, fps=30)
    assert f.shape == (motion.resample(30).frames, 96) and f.dtype == np.float32
    assert np.isfinite(f).all()


def test_features_of_another_rate_are_refused(example):
    """Features carry their frame rate: the model's rate goes through, another is one clear error."""
    motion = drape.read_bvh(MOCAP[0])
    at_model_rate = drape.pose_features(motion, fps=example.dynamics.frame_rate)
    assert at_model_rate.frame_rate == 30.0 and at_model_rate[5:].frame_rate == 30.0
    np.testing.assert_array_equal(example.dynamics.rollout(features=at_model_rate).z, example.dynamics.rollout(motion).z)
    with pytest.raises(drape.DrapeError, match="computed at 120 fps and this model steps at 30 fps"):
        example.dynamics.rollout(features=drape.pose_features(motion))


def test_rollout_shapes_and_determinism(example):
    motion = procedural.walk_turn_stop()
    a = example.dynamics.rollout(motion, groups="drape")
    b = example.dynamics.rollout(motion, groups="drape")
    assert a.z.shape == (motion.frames, 128) and a.v.shape == a.z.shape
    np.testing.assert_array_equal(a.z, b.z)
    np.testing.assert_array_equal(a.z[0], example.dynamics.z_ref)
    assert np.abs(a.z[-1] - a.z[0]).max() > 0  # the motion moved the latent


def test_rollout_from_features_and_batches(example):
    f = drape.pose_features(procedural.walk_turn_stop(), "drape")
    single = example.dynamics.rollout(features=f, init="seed:3")
    z0 = np.stack([example.dynamics.initial_state("seed:3")[0], example.dynamics.z_ref])
    batch = example.dynamics.rollout(features=f, init=z0)
    assert batch.z.shape == (2, len(f), 128)
    np.testing.assert_allclose(batch.z[0], single.z, rtol=0, atol=1e-6)
    seqs = example.dynamics.rollout(features=np.stack([f, f[::-1].copy()]), init=z0)
    assert seqs.z.shape == (2, len(f), 128)
    assert not np.allclose(seqs.z[0], seqs.z[1])
    from_rest = example.dynamics.rollout(features=np.stack([f, f[::-1].copy()]))  # one start for both
    np.testing.assert_array_equal(from_rest.z[:, 0], np.stack([example.dynamics.z_ref] * 2))
    np.testing.assert_array_equal(from_rest.z[1], example.dynamics.rollout(features=f[::-1].copy()).z)


def test_reference_frames_are_dropped_unless_asked(tmp_path):
    clip = next(p for p in MOCAP if "16_27" in p.name)
    raw = drape.read_bvh(clip, drop_reference_frame=False)
    clean = drape.read_bvh(clip)
    assert clean.frames == raw.frames - 1
    np.testing.assert_array_equal(clean.rotations[0], raw.rotations[1])


def test_initial_conditions(example):
    d = example.dynamics
    np.testing.assert_array_equal(d.initial_state("rest")[0], d.z_ref)
    np.testing.assert_array_equal(d.initial_state("seed:5"), d.initial_state("seed:5"))
    assert not np.array_equal(d.initial_state("seed:5"), d.initial_state("seed:6"))
    with pytest.raises(drape.DrapeError, match="bank has 0 rows"):
        d.initial_state("bank:0")
    with pytest.raises(drape.DrapeError, match="not one of"):
        d.initial_state("middle")
    with pytest.raises(drape.DrapeError, match="shape"):
        d.initial_state(np.zeros(5))


def test_a_seeded_start_has_the_latent_banks_spread():
    d = drape.load(EXAMPLE.with_name("drape-trained.glb")).dynamics
    spread = np.asarray(d.core.latent_bank).std(axis=0)
    draws = np.concatenate([d.initial_state(f"seed:{k}") for k in range(400)])
    np.testing.assert_allclose(draws.std(axis=0) / spread, 1, atol=0.2)  # 400 draws: about ±0.07
    assert spread[0] > 3 * spread[-1]  # the leading components are the large ones


def test_gains_must_be_non_negative(example):
    f = np.zeros((10, 96), np.float32)
    with pytest.raises(drape.DrapeError, match="non-negative"):
        example.dynamics.rollout(features=f, stiffness=-1)


def test_nan_features_are_reported_with_the_frame(example):
    f = np.zeros((10, 96), np.float32)
    f[6, 2] = np.nan
    with pytest.raises(drape.DrapeError, match="frame 6"):
        example.dynamics.rollout(features=f)


def test_explicit_groups_and_missing_joints():
    motion = procedural.walk_turn_stop()
    mapping = drape._core.group_preset("drape")
    f1 = drape.pose_features(motion, mapping)
    f2 = drape.pose_features(motion, "drape")
    np.testing.assert_array_equal(f1, f2)
    del mapping["head"]
    with pytest.raises(drape.DrapeError, match="'head' is empty"):
        drape.pose_features(motion, mapping)


def test_the_gil_is_released_during_a_rollout(example):
    f = np.zeros((20000, 96), np.float32)
    ticks = 0
    done = threading.Event()

    def roll():
        example.dynamics.rollout(features=f, threads=1)
        done.set()

    worker = threading.Thread(target=roll)
    worker.start()
    while not done.is_set():
        ticks += 1
        time.sleep(0.001)
    worker.join()
    assert ticks > 20  # with the GIL held, this thread could not have run during the rollout


def test_bad_motion_arrays_are_refused():
    good = procedural.walk_turn_stop(seconds=1.0)
    args = [good.joint_names, good.parents, good.offsets, good.rotations, good.translations, good.frame_time]
    drape.Motion(*args)
    nan = good.rotations.copy()
    nan[3, 2, 0] = np.nan
    with pytest.raises(drape.DrapeError, match="non-finite value at frame 3, joint 'chest'"):
        drape.Motion(*args[:3], nan, *args[4:])
    with pytest.raises(drape.DrapeError, match="unit quaternion"):
        drape.Motion(*args[:3], good.rotations * 2, *args[4:])
    with pytest.raises(drape.DrapeError, match="rotations must be"):
        drape.Motion(*args[:3], good.rotations[:, :-1], *args[4:])
    with pytest.raises(drape.DrapeError, match="frame time"):
        drape.Motion(*args[:5], 0.0)
    bad_parents = good.parents.copy()
    bad_parents[1] = 5
    with pytest.raises(drape.DrapeError, match="parent"):
        drape.Motion(args[0], bad_parents, *args[2:])


def test_the_model_groups_its_own_skeleton(example, example_path, tmp_path):
    from drape.models.dynamics import export, load
    assert example.dynamics.core.joint_groups == drape._core.group_preset("drape")
    # A model whose stored groups differ from the preset (wrists swapped) must follow them.
    swapped = drape._core.group_preset("drape")
    swapped["left_wrist"], swapped["right_wrist"] = swapped["right_wrist"], swapped["left_wrist"]
    reference = load(example_path)
    reference.joint_groups = swapped
    export(reference, tmp_path / "swapped.glb", trained=False)
    model = drape.load(tmp_path / "swapped.glb")
    motion = procedural.walk_turn_stop()
    own = model.dynamics.features(motion)
    np.testing.assert_array_equal(own, drape.pose_features(motion, swapped, fps=30))
    assert not np.array_equal(own, drape.pose_features(motion, "drape", fps=30))
    with pytest.raises(drape.DrapeError, match="all 14 groups"):
        example.dynamics.core.joint_groups = {"head": ["head"]}


def test_zero_sequences_are_refused(example):
    with pytest.raises(drape.DrapeError, match="at least one pose sequence"):
        example.dynamics.rollout(features=np.zeros((0, 10, 96), np.float32))


def test_a_rollout_resumes_from_its_state(example):
    import drape
    from conftest import MOCAP
    dyn = example.dynamics
    features = dyn.features(drape.read_bvh(MOCAP[2]))
    full = dyn.rollout(features=features, stiffness=1.5)
    k = len(features) // 2
    tail = dyn.rollout(features=features[k:], init=full.z[k], velocity=full.v[k], stiffness=1.5)
    np.testing.assert_array_equal(tail.z, full.z[k:])
    with pytest.raises(drape.DrapeError):
        dyn.rollout(features=features, velocity=np.zeros(7))


def test_the_example_avatar_carries_the_default_character(example):
    from drape import procedural
    rig = example.rig
    assert list(rig.joint_names) == procedural.JOINT_NAMES
    body = rig.meshes[0]
    np.testing.assert_allclose(body.weights.sum(axis=1), 1.0, atol=1e-6)
    assert set(np.unique(body.joints[body.weights > 0])) == set(range(len(procedural.JOINT_NAMES)))
    assert body.uvs.min() >= 0 and body.uvs.max() <= 1
    height = body.positions[:, 1].max() - body.positions[:, 1].min()
    assert 1.6 < height < 2.0
    # Every edge of the closed capsules is shared by exactly two triangles.
    tri = body.triangles.astype(np.int64)
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert (counts == 2).all()


def test_read_rig_gives_the_bind_pose():
    import drape
    from conftest import RIGS
    rig = drape.read_rig(next(r for r in RIGS if "mannequiny" in r.name))
    positions = np.concatenate([m.positions for m in rig.meshes])
    # mannequiny's node hierarchy holds a pose; its bind pose is a T-pose: arms spread wide.
    assert np.ptp(positions[:, 0]) > 1.5
    with pytest.raises(drape.DrapeError, match="no such file"):
        drape.read_rig("/nonexistent/rig.glb")


def test_retarget_refuses_groups_of_another_skeleton():
    import drape
    from drape import _core
    from conftest import MOCAP, RIGS
    clip = drape.read_bvh(MOCAP[0])
    rig = drape.read_rig(next(r for r in RIGS if "witch" in r.name))
    clip_groups, rig_groups = drape.joint_groups(clip), drape.joint_groups(rig.joint_names)
    match = _core.match_joints(clip, clip_groups, rig, rig_groups)
    assert len(_core.retarget(clip, clip_groups, rig, rig_groups, match).joint_names) == len(rig.joint_names)
    with pytest.raises(drape.DrapeError, match="another skeleton"):
        _core.retarget(clip, rig_groups, rig, rig_groups, match)



def test_an_x86_64_cpu_older_than_v2_is_named_before_the_core_loads():
    from drape import cpu
    flags = "flags\t\t: fpu sse sse2 " + " ".join(cpu.X86_64_V2)
    assert cpu.missing_x86_64_v2(f"processor : 0\n{flags}\n") == []
    core2 = "flags\t\t: fpu sse sse2 pni ssse3 cx16 lahf_lm"  # a first Core 2 (Merom): no SSE4.1, SSE4.2, POPCNT
    assert cpu.missing_x86_64_v2(core2) == ["popcnt", "sse4_1", "sse4_2"]
    assert cpu.missing_x86_64_v2("no flags here") == []
    cpu.check_cpu()  # this machine runs the core


def test_importing_drape_does_not_load_openimageio_until_an_image_is_written(tmp_path):
    """OpenImageIO's libraries take ~0.4 s to load: every CLI call and farm task paid it before
    drape._image held them."""
    import subprocess
    import sys
    script = f"""
import dataclasses, numpy as np, drape, drape.cli
from drape import rendering
def loaded(): return "libOpenImageIO" in open("/proc/self/maps").read()
before = loaded()
fields = {{f.name: None for f in dataclasses.fields(rendering.RenderedImage)}}
image = rendering.RenderedImage(**{{**fields, "rgb": np.zeros((4, 4, 3), np.float32), "alpha": np.ones((4, 4), np.float32)}})
drape.write_image({str(tmp_path / "x.png")!r}, image)
try:
    drape.write_image({str(tmp_path / "x.bmp")!r}, image)
except drape.DrapeError as e:  # _image's errors are _core's DrapeError (the add-on's own, inside Blender)
    print(before, loaded(), "bmp" in str(e))
try:  # and _core's own errors keep their types once _image is loaded
    drape.load({str(EXAMPLE)!r}).dynamics.rollout(features=np.full((50, 96), 3, np.float32), stiffness=1e30, damping=0)
except drape.NonFiniteError:
    print("NonFiniteError")
"""
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert r.stdout.split() == ["False", "True", "True", "NonFiniteError"], r.stdout + r.stderr
    assert (tmp_path / "x.png").stat().st_size > 0
