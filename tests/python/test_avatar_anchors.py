"""UV anchors, posing and the encoder's pose input through the bindings, on the default character."""
import numpy as np
import pytest

import drape
from drape import _core, character, procedural


@pytest.fixture(scope="module")
def rig():
    return character.make_rig()


@pytest.fixture(scope="module")
def anchors(rig):
    return _core.uv_anchors(rig.meshes[0], 64)


def rest_motion(rig, frames=3):
    offsets = rig.offsets
    J = len(rig.joint_names)
    rotations = np.tile([1.0, 0.0, 0.0, 0.0], (frames, J, 1))
    return drape.Motion(rig.joint_names, rig.parents, offsets, rotations, np.tile(offsets, (frames, 1, 1)), 1 / 30)


def test_anchors_cover_the_body_with_orthonormal_frames(rig, anchors):
    n = len(anchors)
    assert n > 500 and anchors.size == 64
    assert anchors.texels.shape == (n,) and anchors.texels.dtype == np.int32
    assert np.all(np.diff(anchors.texels) > 0) and anchors.texels.max() < 64 * 64
    assert anchors.points.shape == (n, 3) and anchors.points.dtype == np.float32
    assert anchors.joints.shape == (n, 4) and anchors.joints.dtype == np.int32
    assert anchors.weights.shape == (n, 4) and anchors.weights.dtype == np.float32
    f = anchors.frames
    assert f.shape == (n, 3, 3) and f.dtype == np.float32
    np.testing.assert_allclose(np.einsum("nij,nik->njk", f, f), np.broadcast_to(np.eye(3), (n, 3, 3)), atol=1e-5)
    np.testing.assert_allclose(np.linalg.det(f), 1.0, atol=1e-5)
    np.testing.assert_allclose(anchors.weights.sum(axis=1), 1.0, atol=1e-6)
    assert anchors.joints.min() >= 0 and anchors.joints.max() < len(rig.joint_names)
    # On the body: within the mesh's bounds, and four times the texels at twice the size.
    body = rig.meshes[0].positions
    assert np.all(anchors.points >= body.min(axis=0) - 1e-5) and np.all(anchors.points <= body.max(axis=0) + 1e-5)
    assert abs(len(_core.uv_anchors(rig.meshes[0], 128)) / n - 4) < 0.2


def test_posing_at_rest_changes_nothing(rig, anchors):
    rotations, positions = _core.posed_joints(rig, rest_motion(rig))
    J = len(rig.joint_names)
    assert rotations.shape == (3, J, 4) and positions.shape == (3, J, 3) and rotations.dtype == np.float64
    np.testing.assert_allclose(rotations, np.tile([1.0, 0, 0, 0], (3, J, 1)), atol=1e-12)
    np.testing.assert_allclose(positions[1], rig.rest_positions, atol=1e-12)
    q = np.random.default_rng(0).normal(size=(len(anchors), 4)).astype(np.float32)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    means, rots = _core.skin_gaussians(rig, rotations[0], positions[0], anchors.joints, anchors.weights,
                                       anchors.points, q)
    assert means.dtype == np.float32 and rots.dtype == np.float32
    np.testing.assert_allclose(means, anchors.points, atol=1e-6)
    np.testing.assert_allclose(np.abs(np.sum(rots * q, axis=1)), 1.0, atol=1e-6)


def test_a_walk_moves_the_anchors_with_the_body(rig, anchors):
    walk = procedural.walk_turn_stop(seconds=2.0)
    rotations, positions = _core.posed_joints(rig, walk)
    ident = np.tile([1.0, 0, 0, 0], (len(anchors), 1)).astype(np.float32)
    f = walk.frames - 1
    means, rots = _core.skin_gaussians(rig, rotations[f], positions[f], anchors.joints, anchors.weights,
                                       anchors.points, ident)
    # Anchors bound to the pelvis alone move rigidly with it.
    pelvis = 0
    rigid = anchors.weights[:, 0] > 0.999999
    rigid &= anchors.joints[:, 0] == pelvis
    assert rigid.sum() > 10
    w, x, y, z = rotations[f, pelvis]
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    want = (anchors.points[rigid] - rig.rest_positions[pelvis]) @ R.T + positions[f, pelvis]
    np.testing.assert_allclose(means[rigid], want, atol=1e-5)
    np.testing.assert_allclose(np.abs(rots[rigid] @ rotations[f, pelvis]), 1.0, atol=1e-5)
    assert np.linalg.norm(means - anchors.points, axis=1).mean() > 0.1


def test_pose_input_is_zero_at_rest_and_sized_by_the_skeleton(rig):
    J = len(rig.joint_names)
    x = _core.pose_input(rig, rest_motion(rig, 4))
    assert x.shape == (4, 6 * J) and x.dtype == np.float32
    assert not x.any()
    walk = procedural.walk_turn_stop(seconds=2.0)
    y = _core.pose_input(rig, walk)
    assert y.shape == (walk.frames, 6 * J) and np.isfinite(y).all() and np.abs(y).max() > 0.1


def test_bad_arguments_are_refused(rig, anchors):
    m = rest_motion(rig, 1)
    renamed = drape.Motion(["other"] + list(rig.joint_names[1:]), rig.parents, rig.offsets, m.rotations,
                           m.translations, 1 / 30)
    with pytest.raises(drape.DrapeError, match="motion joint 0 is 'other'"):
        _core.pose_input(rig, renamed)
    with pytest.raises(drape.DrapeError, match="motion joint 0 is 'other'"):
        _core.posed_joints(rig, renamed)
    rotations, positions = _core.posed_joints(rig, m)
    joints = anchors.joints.copy()
    joints[5, 0] = 99
    with pytest.raises(drape.DrapeError, match="Gaussian 5 has joint index 99"):
        _core.skin_gaussians(rig, rotations[0], positions[0], joints, anchors.weights, anchors.points,
                             np.tile([1.0, 0, 0, 0], (len(anchors), 1)))
    with pytest.raises(drape.DrapeError, match="weights must have shape"):
        _core.skin_gaussians(rig, rotations[0], positions[0], anchors.joints, anchors.weights[1:], anchors.points,
                             np.tile([1.0, 0, 0, 0], (len(anchors), 1)))
    with pytest.raises(drape.DrapeError, match="size 0"):
        _core.uv_anchors(rig.meshes[0], 0)
    bare = drape.RigMesh("bare", rig.meshes[0].positions, rig.meshes[0].joints, rig.meshes[0].weights,
                         rig.meshes[0].triangles)
    with pytest.raises(drape.DrapeError, match="mesh 'bare' has no UVs"):
        _core.uv_anchors(bare, 64)
