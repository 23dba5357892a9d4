"""Putting avatars and rigs into the scene: everything is read and checked by the core first,
then built, so a bad file leaves the scene untouched."""
import os

import bpy

from . import avatar_file, build, follow
from .core import DrapeError, _core, avatar as drape_avatar


def _name_of(path: str) -> str:
    return os.path.splitext(os.path.basename(path))[0] or "drape"


def _build_rig(rig, name, collection, source):
    """(armature, meshes, warnings); on a failure nothing built stays."""
    created = []
    images_before, materials_before = set(bpy.data.images), set(bpy.data.materials)
    try:
        materials, warnings = build.build_materials(rig, source)
        arm = build.build_armature(rig, name + " rig", collection, source)
        created.append(arm)
        meshes = [build.build_mesh(m, rig.joint_names, arm, collection, materials) for m in rig.meshes]
        created += meshes
        return arm, meshes, warnings
    except Exception:
        for obj in created:
            bpy.data.objects.remove(obj)
        for material in set(bpy.data.materials) - materials_before:
            bpy.data.materials.remove(material)
        for image in set(bpy.data.images) - images_before:
            bpy.data.images.remove(image)
        raise


def import_rig(path: str, collection):
    """An armature, its skinned meshes and their materials from any glTF rig (.glb or .gltf);
    returns (armature, meshes, warnings)."""
    rig = _core.read_rig(bpy.path.abspath(path))
    return _build_rig(rig, _name_of(path), collection, path)


def import_avatar(path: str, scene, collection):
    """The avatar object (an empty carrying the file and the settings) with the avatar's
    armature under it and the template mesh under that."""
    model = drape_avatar.load(bpy.path.abspath(path))
    if model.rig is None:
        raise DrapeError(f"{path}: the avatar file holds no rig")
    name = _name_of(path)
    arm, meshes, _ = _build_rig(model.rig, name, collection, path)
    avatar = bpy.data.objects.new(name, None)
    avatar.empty_display_type = "ARROWS"
    collection.objects.link(avatar)
    arm.parent = avatar
    s = avatar.drape
    s.is_avatar = True
    s.file = avatar_file.image_for(os.path.abspath(bpy.path.abspath(path)))  # not relative to the working folder
    s.trained = model.trained
    s.armature = arm
    s.mesh = meshes[0] if meshes else None
    if model.gaussian_model is not None:  # the viewport draws the Gaussians the mesh stands in for (eye: show it)
        for mesh in meshes:
            mesh.hide_set(True)
    s.frame_start, s.frame_end = scene.frame_start, scene.frame_end
    return avatar


def avatar_of(obj):
    """The avatar `obj` belongs to (itself, or the avatar its armature or mesh hangs from)."""
    while obj is not None:
        if obj.drape.is_avatar:
            return obj
        obj = obj.parent
    return None


def avatar_for(obj):
    """The avatar `obj` belongs to, or else the one avatar that follows armature `obj`."""
    avatar = avatar_of(obj)
    if avatar is not None:
        return avatar
    following = follow.avatars_following(obj)
    if len(following) > 1:
        raise DrapeError(f"{len(following)} avatars follow '{obj.name}' "
                         f"({', '.join(sorted(a.name for a in following))}): select one")
    return following[0] if following else None


def armature_of(obj):
    """The armature a motion should go on: an avatar's, or `obj` itself when it is one."""
    avatar = avatar_of(obj)
    if avatar is not None and avatar.drape.armature is not None:
        return avatar.drape.armature
    while obj is not None:
        if obj.type == "ARMATURE":
            return obj
        obj = obj.parent
    return None
