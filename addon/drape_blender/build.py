"""Builds Blender objects from a core Rig: an armature at the rig's rest pose, its meshes
skinned to it (vertex groups, Armature modifier, UVs), and their glTF materials."""
import os
import urllib.parse

import bpy
import numpy as np
from mathutils import Matrix, Quaternion

from . import axes

MAX_NAME = 63  # bytes Blender keeps of a name


def _check_names(rig, source):
    for name in rig.joint_names:
        if len(name.encode("utf-8")) > MAX_NAME:
            raise ValueError(f"{source}: joint name '{name}' is longer than Blender's {MAX_NAME}-byte limit")


def _bone_lengths(rig) -> np.ndarray:
    """A bone reaches its first child when that child lies ahead of it; otherwise (leaves,
    side branches) it takes a share of its parent's length."""
    positions, parents = np.asarray(rig.rest_positions), np.asarray(rig.parents)
    extent = float(np.ptp(positions, axis=0).max()) or 1.0
    lengths = np.zeros(len(parents))
    for j in range(len(parents)):
        children = np.flatnonzero(parents == j)
        gaps = [np.linalg.norm(positions[c] - positions[j]) for c in children]
        gaps = [g for g in gaps if g > 1e-4 * extent]
        if gaps:
            lengths[j] = min(gaps)
        else:
            lengths[j] = 0.5 * lengths[parents[j]] if parents[j] >= 0 else 0.1 * extent
        lengths[j] = max(lengths[j], 0.02 * extent)
    return lengths


def build_armature(rig, name: str, collection, source: str = "rig"):
    """An armature object whose bones sit at the rig's rest pose, each bone's Y axis along its
    joint's Y axis (so a bone's rest frame is its joint's)."""
    _check_names(rig, source)
    data = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, data)
    collection.objects.link(obj)
    lengths = _bone_lengths(rig)
    positions = axes.points_to_blender(rig.rest_positions)
    view_layer = bpy.context.view_layer
    previous_active = view_layer.objects.active
    view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        bones = []
        for j, joint in enumerate(rig.joint_names):
            bone = data.edit_bones.new(joint)
            bone.head = (0.0, 0.0, 0.0)
            bone.tail = (0.0, float(lengths[j]), 0.0)
            rotation = Matrix(axes.rotations_to_blender(np.array(Quaternion(rig.rest_rotations[j]).to_matrix())))
            bone.matrix = Matrix.Translation(positions[j]) @ rotation.to_4x4()
            parent = rig.parents[j]
            if parent >= 0:
                bone.parent = bones[parent]
            bones.append(bone)
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
        view_layer.objects.active = previous_active
    for pose_bone in obj.pose.bones:
        pose_bone.rotation_mode = "QUATERNION"
    return obj


def build_materials(rig, source: str) -> tuple[list, list]:
    """Blender materials for the rig's glTF materials (index for index), and warnings. Base
    colour, metallic and roughness go on a Principled BSDF, the base colour texture (packed
    from the file's bytes, or loaded from beside the file) multiplied by the factor."""
    images, warnings = [], []
    for texture in rig.textures:
        if texture.encoded:
            image = bpy.data.images.new(texture.name, 8, 8)
            image.pack(data=texture.encoded, data_len=len(texture.encoded))
            image.source = "FILE"
        else:  # beside the file, and only there, as the core reads a glTF's external buffers
            folder = os.path.dirname(os.path.abspath(source))
            path = os.path.normpath(os.path.join(folder, urllib.parse.unquote(texture.uri)))
            image = None
            if os.path.commonpath([folder, path]) != folder:
                warnings.append(f"texture '{texture.uri}' lies outside the glTF's folder: left out")
            else:
                try:
                    image = bpy.data.images.load(path, check_existing=True)
                except RuntimeError:
                    warnings.append(f"texture '{texture.uri}' is not beside {source}: its materials show their "
                                    "base colour")
        images.append(image)
    return [_material(m, images[m.base_color_texture] if m.base_color_texture >= 0 else None)
            for m in rig.materials], warnings


def _material(spec, image):
    material = bpy.data.materials.new(spec.name)
    material.use_nodes = True
    material.diffuse_color = tuple(spec.base_color)  # the viewport's Solid shading
    material.use_backface_culling = not spec.double_sided
    nodes, links = material.node_tree.nodes, material.node_tree.links
    bsdf = next(n for n in nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Base Color"].default_value = tuple(spec.base_color)
    bsdf.inputs["Metallic"].default_value = spec.metallic
    bsdf.inputs["Roughness"].default_value = spec.roughness
    bsdf.inputs["Alpha"].default_value = spec.base_color[3]
    if image is not None:
        texture = nodes.new("ShaderNodeTexImage")
        texture.image, texture.location = image, (-600, 300)
        colour = texture.outputs["Color"]
        if tuple(spec.base_color[:3]) != (1.0, 1.0, 1.0):
            mix = nodes.new("ShaderNodeMix")  # texture x factor, as glTF defines the base colour
            mix.data_type, mix.blend_type, mix.location = "RGBA", "MULTIPLY", (-300, 300)
            mix.inputs["Factor"].default_value = 1.0
            links.new(colour, mix.inputs[6])
            mix.inputs[7].default_value = tuple(spec.base_color)
            colour = mix.outputs[2]
        links.new(colour, bsdf.inputs["Base Color"])
        if spec.alpha_mode != "OPAQUE":
            links.new(texture.outputs["Alpha"], bsdf.inputs["Alpha"])
    if spec.alpha_mode != "OPAQUE" and hasattr(material, "blend_method"):
        material.blend_method = "BLEND" if spec.alpha_mode == "BLEND" else "CLIP"
        material.alpha_threshold = spec.alpha_cutoff
    return material


def build_mesh(rig_mesh, joint_names, armature_obj, collection, materials=()):
    """A mesh object at the rest pose, parented to and deformed by `armature_obj`, each glTF
    part with its material."""
    positions = axes.points_to_blender(rig_mesh.positions)
    triangles = np.asarray(rig_mesh.triangles)
    mesh = bpy.data.meshes.new(rig_mesh.name)
    mesh.from_pydata(positions.tolist(), [], triangles.tolist())
    if len(rig_mesh.uvs):
        uv = np.asarray(rig_mesh.uvs, dtype=np.float32).copy()
        uv[:, 1] = 1.0 - uv[:, 1]  # glTF's v runs down the image, Blender's up
        layer = mesh.uv_layers.new(name="UVMap")
        layer.data.foreach_set("uv", uv[triangles.reshape(-1)].reshape(-1))
    mesh.polygons.foreach_set("use_smooth", np.ones(len(triangles), dtype=bool))
    part_materials = np.asarray(rig_mesh.part_materials)
    if len(part_materials) and len(materials):
        used = sorted({int(k) for k in part_materials})  # -1: a part without a material, an empty slot
        slot = {k: i for i, k in enumerate(used)}
        for k in used:
            mesh.materials.append(materials[k] if k >= 0 else None)
        per_part = np.array([slot[int(k)] for k in part_materials], dtype=np.int32)
        mesh.polygons.foreach_set("material_index", per_part[np.asarray(rig_mesh.triangle_parts)])
    mesh.validate()
    mesh.update()
    obj = bpy.data.objects.new(rig_mesh.name, mesh)
    collection.objects.link(obj)

    joints, weights = np.asarray(rig_mesh.joints), np.asarray(rig_mesh.weights)
    groups = {}
    for vertex, (js, ws) in enumerate(zip(joints, weights)):
        for j, w in zip(js, ws):
            if w > 0:
                if j not in groups:
                    groups[j] = obj.vertex_groups.new(name=joint_names[j])
                groups[j].add([vertex], float(w), "ADD")
    obj.parent = armature_obj
    modifier = obj.modifiers.new("Armature", "ARMATURE")
    modifier.object = armature_obj
    return obj
