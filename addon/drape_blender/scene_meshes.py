"""The scene's evaluated meshes as the core's occluders: every object a render's camera sees
(modifiers, instances and curves as geometry included), in rig axes, less the avatars' own
template meshes, which stand in for the Gaussians and must not hide them."""
import numpy as np

from . import axes
from .core import _core

_GEOMETRY = {"MESH", "CURVE", "SURFACE", "FONT", "META"}


def _triangles(obj_eval):
    """(vertices (n, 3) object space, triangles (m, 3)) of an evaluated object."""
    mesh = obj_eval.to_mesh()
    try:
        mesh.calc_loop_triangles()
        vertices = np.empty(3 * len(mesh.vertices), dtype=np.float32)
        mesh.vertices.foreach_get("co", vertices)
        triangles = np.empty(3 * len(mesh.loop_triangles), dtype=np.uint32)
        mesh.loop_triangles.foreach_get("vertices", triangles)
    finally:
        obj_eval.to_mesh_clear()
    return vertices.reshape(-1, 3), triangles.reshape(-1, 3)


def occluders(depsgraph, exclude) -> _core.OccluderScene:
    """The depsgraph's visible geometry, less the objects in `exclude` (originals)."""
    local = {}  # one triangulation per object, however often it is instanced
    meshes = []
    for instance in depsgraph.object_instances:
        obj = instance.object
        if obj.type not in _GEOMETRY or obj.original in exclude or not getattr(obj, "visible_camera", True):
            continue
        # An object's triangles serve all its instances; geometry a node tree instances on its
        # host (no object of its own) is triangulated each time.
        generated = instance.is_instance and instance.parent is not None and obj.original == instance.parent.original
        if generated:
            vertices, triangles = _triangles(obj)
        else:
            key = obj.original.name_full
            if key not in local:
                local[key] = _triangles(obj)
            vertices, triangles = local[key]
        if not len(triangles):
            continue
        m = np.array(instance.matrix_world, dtype=np.float64)
        world = vertices @ m[:3, :3].T + m[:3, 3]
        meshes.append((axes.points_from_blender(world).astype(np.float32), triangles))
    return _core.OccluderScene(meshes)
