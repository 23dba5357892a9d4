"""The template mesh a Gaussian avatar is anchored on: the character's body and a proxy of its
garment at rest, in one mesh with one UV layout (paper §3.1's tracked template). The captures
show the body with a simulated skirt; the avatar has no separate cloth, so the skirt's
Gaussians need a surface of their own to start from, which the decoder's correctives then move.

UV layout: the body's charts in the top BODY_V of the map, the skirt, opened along a seam, in
the band below it. The skirt proxy is skinned to the pelvis, as the captured skirt's waistband.
"""
from __future__ import annotations

import numpy as np

from . import _core
from .studio.garment import RINGS, SEGMENTS, fit_skirt

BODY_V = 0.72   # the body's charts take v in [0, BODY_V)
SKIRT_V = (0.75, 0.99)


def _skirt_with_seam(rig: _core.Rig) -> _core.RigMesh:
    """fit_skirt's rest shape with its seam column doubled, so no triangle wraps around in UV."""
    skirt, _ = fit_skirt(rig)
    grid = np.asarray(skirt.positions).reshape(RINGS, SEGMENTS, 3)
    verts = np.concatenate([grid, grid[:, :1]], axis=1).reshape(-1, 3)
    cols = SEGMENTS + 1
    tris = []
    for r in range(RINGS - 1):
        for s in range(SEGMENTS):
            a, b = r * cols + s, r * cols + s + 1
            tris += [(a, b, b + cols), (a, b + cols, a + cols)]
    u, v = np.meshgrid(np.arange(cols) / SEGMENTS, np.linspace(0, 1, RINGS))
    uv = np.stack([0.01 + 0.98 * u.reshape(-1), SKIRT_V[0] + (SKIRT_V[1] - SKIRT_V[0]) * v.reshape(-1)], 1)
    n = len(verts)
    joints = np.repeat(np.asarray(skirt.joints)[:1], n, axis=0)
    weights = np.repeat(np.asarray(skirt.weights)[:1], n, axis=0)
    return _core.RigMesh("skirt", verts.astype(np.float32), joints, weights, np.array(tris, np.uint32),
                         uvs=uv.astype(np.float32))


def template_rig(rig: _core.Rig) -> _core.Rig:
    """The rig with one mesh, body and skirt proxy, whose UVs anchor the avatar's Gaussians; the
    first triangles keep the body's material part 0, the skirt's are part 1."""
    if not rig.meshes or rig.meshes[0].uvs is None or len(rig.meshes[0].uvs) == 0:
        raise _core.DrapeError("the character's first mesh needs UVs to anchor Gaussians on")
    body = rig.meshes[0]
    skirt = _skirt_with_seam(rig)
    body_uv = np.asarray(body.uvs, np.float64) * [1.0, BODY_V]
    offset = len(body.positions)
    positions = np.concatenate([body.positions, skirt.positions])
    mesh = _core.RigMesh("avatar", positions.astype(np.float32), np.concatenate([body.joints, skirt.joints]),
                         np.concatenate([body.weights, skirt.weights]),
                         np.concatenate([body.triangles, np.asarray(skirt.triangles) + offset]).astype(np.uint32),
                         uvs=np.concatenate([body_uv, skirt.uvs]).astype(np.float32),
                         triangle_parts=np.concatenate([np.zeros(len(body.triangles)), np.ones(len(skirt.triangles))]).astype(np.int32))
    return _core.Rig(rig.joint_names, rig.parents, rig.rest_rotations, rig.rest_positions, [mesh])
