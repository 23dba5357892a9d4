"""The core's rollout equals the PyTorch reference on the same weights."""
import numpy as np
import pytest
import torch

import drape
from drape.models.dynamics import LatentDynamics, export, load

from conftest import MOCAP

STEPS = 300


@pytest.fixture(scope="module")
def reference(example_path):
    return load(example_path).eval()


def looped_features(example, clip, frames):
    """Features of the clip at the model's rate, played forward and back until `frames` long
    (the shorter CMU clips last under 300 frames at 30 fps)."""
    motion = drape.read_bvh(clip).resample(example.dynamics.frame_rate)
    rotations = motion.rotations
    while len(rotations) < frames:
        rotations = np.concatenate([rotations, rotations[::-1][1:]])
    looped = drape.Motion(motion.joint_names, motion.parents, motion.offsets, rotations[:frames],
                          np.broadcast_to(motion.offsets, (frames,) + motion.offsets.shape).copy(), motion.frame_time)
    return drape.pose_features(looped)


def relative_error(a, b):
    return np.abs(a - b).max() / max(1.0, np.abs(b).max())


def test_the_shared_clips_are_there():
    assert len(MOCAP) >= 8, "../shared/data/mocap is missing: the parity tests below would not run"


@pytest.mark.parametrize("clip", MOCAP, ids=lambda p: p.stem)
def test_core_matches_pytorch_on_each_cmu_clip(example, reference, clip):
    features = looped_features(example, clip, STEPS + 1)
    core = example.dynamics.rollout(features=features, init="seed:1", stiffness=1.5, damping=0.8, pose_response=1.2)
    z0 = torch.from_numpy(example.dynamics.initial_state("seed:1"))
    with torch.inference_mode():
        z, v = reference(torch.from_numpy(features)[None], z0, pose=1.2, damping=0.8, spring=1.5)
    # 1e-4 is the requirement; with bf16-valued weights the core does much better.
    assert relative_error(core.z, z[0].numpy()) < 1e-5
    assert relative_error(core.v, v[0].numpy()) < 1e-5
    assert np.abs(core.z[-1] - core.z[0]).max() > 1e-2  # the clip actually drove the latent


@pytest.mark.parametrize("batch", [5, 16])  # 16 rows may run on AMX tiles
def test_batched_core_matches_pytorch(example, reference, batch, isa):
    assert isa in drape._core.system()["kernels"]["dense layers (dynamics)"]
    features = looped_features(example, MOCAP[0], STEPS + 1)
    z0 = np.random.default_rng(0).standard_normal((batch, 128)).astype(np.float32)
    core = example.dynamics.rollout(features=features, init=z0)
    with torch.inference_mode():
        z, _ = reference(torch.from_numpy(features)[None], torch.from_numpy(z0))
    assert relative_error(core.z, z.numpy()) < 1e-5


def test_the_implicit_update_and_the_state_clamp_match_pytorch(example, reference, tmp_path):
    """The stable update and the clamped network inputs, on a state that starts past the clamp."""
    reference.integrator, reference.state_clip = "implicit_spring_damper", 0.5
    try:
        export(reference, tmp_path / "implicit.glb", trained=False)
    finally:
        reference.integrator, reference.state_clip = "semi_implicit_euler", float("inf")
    core = drape.load(tmp_path / "implicit.glb").dynamics
    assert core.core.integrator == "implicit_spring_damper" and core.core.state_clip == 0.5
    back = load(tmp_path / "implicit.glb")
    features = looped_features(example, MOCAP[1], STEPS + 1)
    z0 = np.random.default_rng(1).standard_normal((3, 128)).astype(np.float32) * 3
    rolled = core.rollout(features=features, init=z0, stiffness=4.0, damping=0.5, pose_response=2.0)
    with torch.inference_mode():
        z, v = back(torch.from_numpy(features)[None], torch.from_numpy(z0), pose=2.0, damping=0.5, spring=4.0)
    assert relative_error(rolled.z, z.numpy()) < 1e-4
    assert relative_error(rolled.v, v.numpy()) < 1e-4


def test_the_pose_force_limit_and_the_latent_radius_match_pytorch(example, reference, tmp_path):
    """A range small enough that the limit bites on most steps, and a radius the latent reaches:
    the same numbers in both, kept through the file, and each limit changed them."""
    features = looped_features(example, MOCAP[2], STEPS + 1)
    z0 = torch.from_numpy(example.dynamics.initial_state("rest")).reshape(1, -1)
    with torch.inference_mode():
        free, _ = reference(torch.from_numpy(features)[None], z0, pose=2.0)
    reference.pose_force_range = torch.full((128,), 0.02)
    try:
        with torch.inference_mode():
            limited, _ = reference(torch.from_numpy(features)[None], z0, pose=2.0)
        reach = float(torch.linalg.vector_norm(limited[0] - reference.z_ref, dim=-1).max())
        reference.latent_radius = 0.5 * reach
        export(reference, tmp_path / "limited.glb", trained=False)
        with torch.inference_mode():
            z, v = reference(torch.from_numpy(features)[None], z0, pose=2.0)
    finally:
        reference.pose_force_range, reference.latent_radius = torch.zeros(0), float("inf")
    core = drape.load(tmp_path / "limited.glb").dynamics
    np.testing.assert_array_equal(core.core.tensors()["pose_force_range"], np.full(128, 0.02, np.float32))
    assert core.core.latent_radius == pytest.approx(0.5 * reach)
    rolled = core.rollout(features=features, init="rest", pose_response=2.0)
    assert relative_error(rolled.z, z[0].numpy()) < 1e-5
    assert relative_error(rolled.v, v[0].numpy()) < 1e-5
    assert np.abs(limited[0].numpy() - free[0].numpy()).max() > 1e-2
    assert np.linalg.norm(rolled.z - reference.z_ref.numpy(), axis=1).max() <= 0.5 * reach * (1 + 1e-5)


def test_the_pose_force_limit_is_the_identity_within_the_range_and_never_past_twice_it():
    from drape.models.dynamics import limit_pose_force
    a = torch.tensor([0.5])
    g = torch.linspace(-10, 10, 2001)
    out = limit_pose_force(g, a)
    inside = g.abs() <= 0.5
    assert torch.equal(out[inside], g[inside])
    assert (out.abs() <= 1.0).all() and (torch.sign(out) == torch.sign(g)).all()
    assert (torch.diff(out) >= 0).all()  # monotonic
    near = limit_pose_force(torch.tensor([0.5 + 1e-3]), a)  # slope 1 across the edge
    assert abs(float(near) - (0.5 + 1e-3)) < 1e-5


def test_the_pose_force_range_is_the_largest_force_of_the_frames_given():
    model = LatentDynamics(latent_dim=8)
    rng = np.random.default_rng(0)
    seqs = [(rng.standard_normal((30, 96)).astype(np.float32), rng.standard_normal((30, 8)).astype(np.float32))
            for _ in range(2)]
    model.fit_pose_force_range(seqs)
    with torch.no_grad():
        g = [model.nets["pose_force"](model.net_input(model.standardize(torch.from_numpy(f[1:])), torch.from_numpy(z[:-1]),
                                                      torch.from_numpy(z[:-1] - np.concatenate([z[:1], z[:-2]]))))
             for f, z in seqs]
    np.testing.assert_allclose(model.pose_force_range.numpy(), torch.cat(g).abs().amax(0).numpy(), rtol=1e-6)


def test_shipped_weights_are_bfloat16_values(example, reference):
    assert example.dynamics.core.bf16_weights
    for layer in reference.modules():
        if isinstance(layer, torch.nn.Linear):
            assert torch.equal(layer.weight, layer.weight.to(torch.bfloat16).float())


def test_rounding_changes_only_the_weights_and_little():
    torch.manual_seed(3)
    model = LatentDynamics(latent_dim=16, width=32).init_at_rest()
    before = {k: v.clone() for k, v in model.state_dict().items()}
    model.round_weights_to_bfloat16()
    for name, value in model.state_dict().items():
        if name.endswith(".weight"):
            assert torch.equal(value, value.to(torch.bfloat16).float()), name
            assert torch.allclose(value, before[name], rtol=2 ** -8, atol=0), name
        else:
            assert torch.equal(value, before[name]), name
    assert model.to_core().bf16_weights


def test_weights_that_are_not_bfloat16_values_match_pytorch_too(example, reference, isa):
    """Arbitrary float32 weights (from other tools) take the core's two-part path."""
    torch.manual_seed(5)
    model = LatentDynamics().init_at_rest().eval()
    for name in ("feature_mean", "feature_std", "z_ref"):
        getattr(model, name).copy_(getattr(reference, name))
    core = model.to_core()
    assert not core.bf16_weights
    features = looped_features(example, MOCAP[2], STEPS + 1)
    for batch in (1, 16):
        z0 = np.random.default_rng(batch).standard_normal((batch, 128)).astype(np.float32)
        z, v = drape._core.rollout(core, features[None], z0, 1.2, 0.8, 1.5)
        with torch.inference_mode():
            zt, vt = model(torch.from_numpy(features)[None], torch.from_numpy(z0), pose=1.2, damping=0.8, spring=1.5)
        assert relative_error(z, zt.numpy()) < 1e-4, batch
        assert relative_error(v, vt.numpy()) < 1e-4, batch


def test_export_round_trips_the_weights(tmp_path):
    torch.manual_seed(4)
    model = LatentDynamics(latent_dim=16, width=32, frame_rate=24).init_at_rest()
    with torch.no_grad():
        model.latent_bank = torch.randn(7, 16)
        model.z_ref.copy_(torch.randn(16))
    path = tmp_path / "m.glb"
    export(model, path, trained=True, trained_on="a test", command="pytest")
    back = load(path)
    for (name, a), (_, b) in zip(model.state_dict().items(), back.state_dict().items()):
        assert torch.equal(a, b), name
    avatar = drape.load(path)
    assert avatar.trained and avatar.provenance.trained_on == "a test"
    assert avatar.dynamics.bank_size == 7 and avatar.dynamics.frame_rate == 24
    np.testing.assert_array_equal(avatar.dynamics.initial_state("bank:6")[0], model.latent_bank[6].numpy())
