"""Install and enable the add-on; import the example avatar and every shared rig."""
import numpy as np

import bpy
import session

a = session.args()
bpy.ops.wm.read_factory_settings(use_empty=True)
addon = session.enable_addon(a["zip"])
core, axes = addon.drape._core, addon.axes
result = {"version": bpy.app.version_string}

scene = session.clear_scene()
bpy.ops.drape.import_avatar(filepath=a["example"])
avatar = bpy.context.view_layer.objects.active
s = avatar.drape
assert s.is_avatar and bpy.path.abspath(s.file.filepath) == a["example"] and not s.trained
arm, mesh = s.armature, s.mesh
rig = addon.drape.load(a["example"]).rig
assert arm.parent == avatar and mesh.parent == arm
assert sorted(b.name for b in arm.data.bones) == sorted(rig.joint_names)
heads = np.array([arm.data.bones[name].head_local for name in rig.joint_names])
assert np.abs(heads - axes.points_to_blender(rig.rest_positions)).max() < 1e-5, "bones are not at the rest pose"
assert [arm.data.bones[n].parent.name if arm.data.bones[n].parent else None for n in rig.joint_names] == [
    rig.joint_names[p] if p >= 0 else None for p in rig.parents]
assert len(mesh.data.vertices) == len(rig.meshes[0].positions)
assert mesh.modifiers["Armature"].object == arm
assert {g.name for g in mesh.vertex_groups} <= set(rig.joint_names)
assert mesh.data.uv_layers, "the template mesh has no UVs"
result["avatar"] = {"bones": len(arm.data.bones), "vertices": len(mesh.data.vertices)}


def evaluated_positions(obj):
    obj_eval = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    co = np.empty(3 * len(obj_eval.data.vertices))
    obj_eval.data.vertices.foreach_get("co", co)
    world = np.array(obj.matrix_world)
    return co.reshape(-1, 3) @ world[:3, :3].T + world[:3, 3]


result["rigs"] = {}
for path in a["rigs"]:
    session.clear_scene()
    bpy.ops.drape.import_rig(filepath=path)
    arm = bpy.context.view_layer.objects.active
    rig = core.read_rig(path)
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    assert arm.type == "ARMATURE" and len(arm.data.bones) == len(rig.joint_names), path
    assert len(meshes) == len(rig.meshes), path
    for obj, rig_mesh in zip(meshes, rig.meshes):
        assert obj.data.uv_layers and obj.vertex_groups, f"{path}: {obj.name} lacks UVs or vertex groups"
        # Skinned and deformed by the armature at rest, the mesh sits where the file puts it.
        err = np.abs(evaluated_positions(obj) - axes.points_to_blender(rig_mesh.positions)).max()
        assert err < 1e-4, f"{path}: {obj.name} moves by {err} at rest"
    result["rigs"][path.rsplit("/", 1)[-1]] = {"bones": len(arm.data.bones), "meshes": len(meshes)}
session.report(result)
