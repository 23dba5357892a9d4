"""The whole avatar: the core's posed Gaussians against the PyTorch reference on the same
weights, and the Gaussian avatar in the avatar file."""
import numpy as np
import pytest
import torch

from drape import _core, character, procedural
from drape.avatar import load
from drape.models.decoder import preset
from drape.models.gaussian_avatar import GaussianAvatar, core_model, quat_mul, quat_to_matrix


@pytest.fixture(scope="module")
def rig():
    return character.make_rig()


def _avatar(rig, seed=0, size=32):
    torch.manual_seed(seed)
    anchors = _core.uv_anchors(rig.meshes[0], size)
    model = GaussianAvatar(preset("tiny", joints=len(rig.joint_names)), anchors, np.asarray(rig.rest_positions))
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():  # away from the initial zeros and identities, so every term is tested
        for p in model.parameters():
            p.add_(0.05 * torch.randn(p.shape, generator=g))
    return model


def test_posed_gaussians_match_pytorch(rig):
    model = _avatar(rig)
    motion = procedural.walk_turn_stop(fps=30.0)
    frames = [0, 40, 80]
    z = np.random.default_rng(1).normal(size=(motion.frames, 128)).astype(np.float32)
    core = _core.GaussianAvatar(core_model(model, trained=False, bfloat16=False), rig)
    assert len(core) == len(model.texels)
    out = core.posed(motion, z, threads=2)
    pose_in = torch.from_numpy(_core.pose_input(rig, motion))
    rot, pos = (torch.from_numpy(a).float() for a in _core.posed_joints(rig, motion))
    with torch.no_grad():
        ref = model(pose_in[frames], torch.from_numpy(z[frames]), rot[frames], pos[frames])
    names = ("means", "rotations", "scales", "opacities", "sh")
    for name, r in zip(names, ref):
        c = out[name][frames]
        if name == "rotations":  # q and -q are one rotation
            c, r = quat_to_matrix(torch.from_numpy(c)).numpy(), quat_to_matrix(r).numpy()
        r = np.asarray(r)
        err = np.abs(c - r).max() / np.abs(r).max()
        assert err < 1e-4, f"{name}: relative error {err:.2e}"
    # the walk moves the Gaussians: the comparison is not of a rest pose
    assert np.abs(out["means"][80] - out["means"][0]).max() > 0.05
    # and turns their view-dependent colour with them: each Gaussian's SH rows 1.. are its
    # canonical ones turned by the rotation skinning gave it (the one of the Gaussian's own
    # rotation, which is skinning's times the canonical one)
    with torch.no_grad():
        canonical = model.canonical(pose_in[frames], torch.from_numpy(z[frames]))
    own = quat_mul(torch.from_numpy(out["rotations"][frames]), canonical[1] * torch.tensor([1.0, -1, -1, -1]))
    turned = _core.sh_rotations(model.config.sh_degree, own.reshape(-1, 4).double().numpy())
    want = (torch.from_numpy(turned).reshape(3, -1, *turned.shape[1:]) @ canonical[4][:, :, 1:]).numpy()
    np.testing.assert_allclose(out["sh"][frames][:, :, 1:], want, atol=2e-4 * np.abs(want).max())
    assert np.abs(out["sh"][80][:, 1:] - canonical[4][2, :, 1:].numpy()).max() > 0.1 * np.abs(want).max()


def test_an_untrained_decoder_leaves_the_template(rig):
    anchors = _core.uv_anchors(rig.meshes[0], 32)
    model = GaussianAvatar(preset("tiny", joints=len(rig.joint_names)), anchors, np.asarray(rig.rest_positions))
    core = _core.GaussianAvatar(core_model(model, trained=False, bfloat16=False), rig)
    rest = procedural.walk_turn_stop(fps=30.0)
    out = core.posed(rest, np.zeros((rest.frames, 128), np.float32))
    canonical = core.canonical(np.zeros((32, 32, model.config.head_channels), np.float32))
    np.testing.assert_allclose(canonical["means"], np.asarray(anchors.points), atol=1e-6)
    assert np.all(out["opacities"] > 0.89) and out["sh"].shape[2] == 9


def test_the_avatar_file_keeps_the_gaussian_avatar(rig, tmp_path, example_path):
    model = _avatar(rig, seed=2)
    a = _core.read_avatar(str(example_path))
    a.gaussian_avatar = core_model(model, trained=False, bfloat16=False)
    path = tmp_path / "with-decoder.glb"
    _core.write_avatar(str(path), a)
    back = load(path)
    assert back.gaussian_model is not None and not back.gaussian_model.trained
    for name in ("decoder.head.weight", "offsets", "encoder.layers.0.bias"):
        np.testing.assert_array_equal(back.gaussian_model.tensor(name), a.gaussian_avatar.tensor(name))
    assert len(back.require_gaussians()) == len(model.texels)
    text = back.describe()
    assert "UNTRAINED" in text and "N_in=16" in text
    # a file from before the decoder still loads for baking, and says it cannot render
    old = load(example_path)
    assert old.gaussian_model is None and "no decoder" in old.describe()
    with pytest.raises(_core.DrapeError, match="no Gaussian avatar"):
        old.require_gaussians()


def test_mismatched_avatars_are_refused(rig, tmp_path, example_path):
    model = _avatar(rig)
    gm = core_model(model, trained=False, bfloat16=False)
    a = _core.read_avatar(str(example_path))
    a.gaussian_avatar = gm
    other = _core.Rig([*rig.joint_names, "extra"], np.append(rig.parents, 0).astype(np.int32),
                      np.vstack([rig.rest_rotations, [[1, 0, 0, 0]]]), np.vstack([rig.rest_positions, [[0, 1, 0]]]),
                      list(rig.meshes))
    with pytest.raises(_core.DrapeError, match="reads 21 joints, the rig has 22"):
        _core.GaussianAvatar(gm, other)
    # another UV layout: the same mesh with its UVs mirrored anchors other texels
    mesh = rig.meshes[0]
    flipped = _core.RigMesh(mesh.name, mesh.positions, mesh.joints, mesh.weights, mesh.triangles,
                            uvs=np.asarray(mesh.uvs) * [-1, 1] + [1, 0])
    moved = _core.Rig(rig.joint_names, rig.parents, rig.rest_rotations, rig.rest_positions, [flipped])
    with pytest.raises(_core.DrapeError, match="other texels"):
        _core.GaussianAvatar(gm, moved)
    bad = _core.GaussianAvatarModel(gm.config_json, gm.texels, {n: gm.tensor(n) for n in gm.tensor_names()}, 3)
    a.gaussian_avatar = bad
    with pytest.raises(_core.DrapeError, match="template_mesh 3"):
        _core.write_avatar(str(tmp_path / "bad.glb"), a)
    assert not (tmp_path / "bad.glb").exists()


def test_bfloat16_tensors_cost_little(rig):
    from drape.rendering import render_gaussians
    from drape.render_avatar import look_at

    model = _avatar(rig, seed=4)
    with torch.no_grad():
        model.decoder.head.weight.mul_(0.2)  # correctives of a trained avatar's size
        gen = torch.Generator().manual_seed(5)  # canonical maps away from their start, as trained ones are
        for name, std in (("offsets", 0.01), ("rotations", 0.3), ("log_scales", 0.3), ("colours", 0.5),
                          ("opacity_logits", 1.0)):
            getattr(model, name).add_(std * torch.randn(getattr(model, name).shape, generator=gen))
    motion = procedural.walk_turn_stop(fps=30.0)
    z = np.random.default_rng(2).normal(size=(motion.frames, 128)).astype(np.float32)
    full = _core.GaussianAvatar(core_model(model, trained=False, bfloat16=False), rig).posed(motion, z, first=60, count=1)
    half = _core.GaussianAvatar(core_model(model, trained=False), rig).posed(motion, z, first=60, count=1)
    assert 0 < np.abs(full["means"] - half["means"]).max() < 2e-3
    view = look_at([1.0, 1.2, 3.0], [1.0, 0.9, 0.0], 128, 128, 150.0)
    names = ("means", "rotations", "scales", "opacities", "sh")
    a, b = (render_gaussians(*(g[n][0] for n in names), view) for g in (full, half))
    mask = a.alpha > 0.5
    assert mask.sum() > 200
    psnr = 10 * np.log10(1 / np.mean((a.rgb - b.rgb)[mask] ** 2))
    assert psnr > 40, psnr
