"""Install and enable the add-on; import the example avatar and every shared rig."""
import re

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
        # Every triangle shows its glTF part's material: base colour on the BSDF and in Solid shading.
        index = np.empty(len(obj.data.polygons), dtype=np.int32)
        obj.data.polygons.foreach_get("material_index", index)
        for t in range(0, len(index), max(1, len(index) // 50)):
            spec = rig.materials[rig_mesh.part_materials[rig_mesh.triangle_parts[t]]]
            material = obj.data.materials[int(index[t])]
            bsdf = next(n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
            assert material.name.startswith(spec.name), f"{path}: triangle {t} has {material.name}, not {spec.name}"
            assert np.allclose(material.diffuse_color, spec.base_color, atol=1e-6), (material.name, spec.name)
            if spec.base_color_texture < 0:
                assert np.allclose(bsdf.inputs["Base Color"].default_value, spec.base_color, atol=1e-6)
            else:  # the texture packed from the file's bytes, decoded by Blender
                source = bsdf.inputs["Base Color"].links[0].from_node
                image = (source if source.type == "TEX_IMAGE" else source.inputs[6].links[0].from_node).image
                assert image.packed_file is not None and image.size[0] > 0, f"{path}: {material.name}'s texture"
    result["rigs"][path.rsplit("/", 1)[-1]] = {
        "bones": len(arm.data.bones), "meshes": len(meshes),
        "materials": sorted({re.sub(r"\.\d{3}$", "", m.name) for o in meshes for m in o.data.materials}),
        "textures": sorted(f"{i.size[0]}x{i.size[1]}" for i in bpy.data.images if i.packed_file is not None)}
session.report(result)
