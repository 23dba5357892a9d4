"""Operators: import (avatar, rig, motion), bake, packing the avatar file, following a character. Each reports a failure as one line naming
the problem and leaves the scene as it was."""
import os
import sys
import time

import bpy
from bpy.props import EnumProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from . import avatar_file, bake, follow, motion_import, scene_import
from .core import DrapeError, _core

_EXPECTED = (DrapeError, OSError, ValueError, RuntimeError)


def _fail(op, error) -> set:
    op.report({"ERROR"}, str(error))
    if bpy.app.background:  # one line a farm's log can be searched for, before Blender's traceback
        print(f"drape: error: {error}", file=sys.stderr)
    return {"CANCELLED"}


# A fixed list: Blender keeps pointers into enum items, so they must outlive every redraw.
_GROUP_ITEMS = [("AUTO", "Auto", "Recognise the skeleton by its joint names")] + [
    (name, name, f"The '{name}' joint-name preset") for name in _core.group_preset_names()]


# The `avatar` argument of the operators that act on one avatar.
_AVATAR_NAME = StringProperty(name="Avatar", default="", description="Name of the avatar object (default: the active one)")


def _named_avatar(op, context, find=scene_import.avatar_of):
    """The avatar op.avatar names, or the active object's avatar (`find` says whose)."""
    return find(bpy.data.objects.get(op.avatar) if op.avatar else context.active_object)


def _groups(mapping_path: str, preset: str):
    """What drape.joint_groups takes: a JSON map's path, a preset name, or None for auto."""
    if mapping_path:
        return bpy.path.abspath(mapping_path)
    return None if preset == "AUTO" else preset


class DRAPE_OT_import_avatar(bpy.types.Operator, ImportHelper):
    """Import a Drape avatar file: its rig, template mesh and dynamics settings"""
    bl_idname = "drape.import_avatar"
    bl_label = "Import Drape Avatar"
    bl_options = {"REGISTER", "UNDO"}
    filename_ext = ".glb"
    filter_glob: StringProperty(default="*.glb", options={"HIDDEN"})

    def execute(self, context):
        try:
            avatar = scene_import.import_avatar(self.filepath, context.scene, context.collection)
        except _EXPECTED as e:
            return _fail(self, e)
        context.view_layer.objects.active = avatar
        if not avatar.drape.trained:
            self.report({"WARNING"}, f"{avatar.name}: the avatar's dynamics model is UNTRAINED")
        return {"FINISHED"}


class DRAPE_OT_import_rig(bpy.types.Operator, ImportHelper):
    """Import a rigged character from glTF (.glb or .gltf) through Drape's reader"""
    bl_idname = "drape.import_rig"
    bl_label = "Import Rig (glTF)"
    bl_options = {"REGISTER", "UNDO"}
    filename_ext = ".glb"
    filter_glob: StringProperty(default="*.glb;*.gltf", options={"HIDDEN"})

    def execute(self, context):
        try:
            arm, _meshes, warnings = scene_import.import_rig(self.filepath, context.collection)
        except _EXPECTED as e:
            return _fail(self, e)
        for warning in warnings:
            self.report({"WARNING"}, warning)
        context.view_layer.objects.active = arm
        return {"FINISHED"}


class DRAPE_OT_import_motion(bpy.types.Operator, ImportHelper):
    """Put a BVH motion on the active avatar's (or armature's) skeleton, retargeted by joint names"""
    bl_idname = "drape.import_motion"
    bl_label = "Import Motion (BVH)"
    bl_options = {"REGISTER", "UNDO"}
    filename_ext = ".bvh"
    filter_glob: StringProperty(default="*.bvh", options={"HIDDEN"})
    source_groups: EnumProperty(name="Clip skeleton", items=_GROUP_ITEMS,
                                description="Which joint-name preset the clip's skeleton follows")
    target_groups: EnumProperty(name="Armature skeleton", items=_GROUP_ITEMS,
                                description="Which joint-name preset the armature follows")
    clip_mapping: StringProperty(name="Clip map", subtype="FILE_PATH", default="",
                                 description="JSON file mapping each of the 14 groups to the clip's joints "
                                             "(overrides the clip preset)")
    mapping: StringProperty(name="Armature map", subtype="FILE_PATH", default="",
                            description="JSON file mapping each of the 14 groups to the armature's bones "
                                        "(overrides the armature preset)")

    def execute(self, context):
        target = scene_import.armature_of(context.active_object)
        if target is None:
            return _fail(self, "select an avatar or an armature to put the motion on")
        avatar = scene_import.avatar_of(target)
        if avatar is not None and follow.is_following(avatar):
            return _fail(self, f"'{avatar.name}' follows an armature: put the motion on that armature, "
                               "or Stop Following first")
        groups = _groups(self.mapping, self.target_groups)
        try:
            action, frames = motion_import.import_motion(
                bpy.path.abspath(self.filepath), target, context.scene,
                source_groups=_groups(self.clip_mapping, self.source_groups), groups=groups)
        except _EXPECTED as e:
            return _fail(self, e)
        avatar = scene_import.avatar_of(target)
        if avatar is not None:
            avatar.drape.frame_start, avatar.drape.frame_end = context.scene.frame_start, context.scene.frame_end
        self.report({"INFO"}, f"'{action.name}': {frames} frames on '{target.name}'")
        return {"FINISHED"}


class DRAPE_OT_bake(bpy.types.Operator):
    """Bake the avatar's latent dynamics over its frame range into keyframed custom properties.
    A range starting inside the last bake continues from its state there; Esc cancels and keeps
    the previous bake"""
    bl_idname = "drape.bake"
    bl_label = "Bake Latent Dynamics"
    bl_options = {"REGISTER", "UNDO"}
    avatar: _AVATAR_NAME

    _job = None
    _timer = None

    def _avatar(self, context):
        if self.avatar and bpy.data.objects.get(self.avatar) is None:
            raise DrapeError(f"no object named '{self.avatar}'")
        found = _named_avatar(self, context, scene_import.avatar_for)
        if found is None:
            raise DrapeError("select a Drape avatar, or the armature an avatar follows, or give the avatar's name")
        return found

    def execute(self, context):
        try:
            count = bake.BakeJob(context.scene, self._avatar(context)).run()
        except _EXPECTED as e:
            return _fail(self, e)
        self.report({"INFO"}, f"baked {count} frames")
        return {"FINISHED"}

    def invoke(self, context, event):
        try:
            self._job = bake.BakeJob(context.scene, self._avatar(context))
        except _EXPECTED as e:
            return _fail(self, e)
        wm = context.window_manager
        wm.progress_begin(0, 100)
        self._timer = wm.event_timer_add(0.01, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _end(self, context):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)
        self._job.release()

    def modal(self, context, event):
        if event.type == "ESC":
            self._end(context)
            self.report({"WARNING"}, "bake cancelled; the previous bake is unchanged")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"RUNNING_MODAL"}
        job = self._job
        deadline = time.perf_counter() + 0.05
        remaining = 1
        try:
            while remaining and time.perf_counter() < deadline:
                remaining = job.sample(8)
        except Exception as e:  # e.g. the armature was deleted mid-bake: still one report, scene put back
            self._end(context)
            return _fail(self, e if isinstance(e, _EXPECTED) else f"bake stopped: {type(e).__name__}: {e}")
        context.window_manager.progress_update(int(100 * job.progress))
        context.workspace.status_text_set(f"Drape: baking {job.progress:.0%} (Esc to cancel)")
        if remaining:
            return {"RUNNING_MODAL"}
        try:
            self._end(context)
            job.commit(job.rollout())
        except _EXPECTED as e:
            return _fail(self, e)
        self.report({"INFO"}, f"baked {len(job.key_frames)} frames")
        return {"FINISHED"}


class DRAPE_OT_pack_avatar_file(bpy.types.Operator):
    """Pack the avatar's file into the .blend (so a farm node needs no other file), or unpack it
    and read it from its path again"""
    bl_idname = "drape.pack_avatar_file"
    bl_label = "Pack Avatar File"
    bl_options = {"REGISTER", "UNDO"}
    avatar: _AVATAR_NAME

    def execute(self, context):
        avatar = _named_avatar(self, context)
        if avatar is None or avatar.drape.file is None:
            return _fail(self, "select a Drape avatar with an avatar file to pack")
        image = avatar.drape.file
        try:
            if image.packed_file is None:
                image.pack()
            else:  # back to the file at its path, written there from the packed copy if it is gone
                path = bpy.path.abspath(image.filepath, library=image.library)
                image.unpack(method="USE_ORIGINAL" if os.path.exists(path) else "WRITE_ORIGINAL")
        except RuntimeError as e:
            return _fail(self, f"{image.filepath}: {e}")
        self.report({"INFO"}, f"avatar file {avatar_file.describe(image)}")
        return {"FINISHED"}


class DRAPE_OT_follow_armature(bpy.types.Operator):
    """Make the avatar follow a character's armature live (its actions, NLA and constraints),
    retargeted through the joint groups; the avatar's own animation is set aside"""
    bl_idname = "drape.follow_armature"
    bl_label = "Follow Armature"
    bl_options = {"REGISTER", "UNDO"}
    avatar: _AVATAR_NAME
    source: StringProperty(name="Armature", default="",
                           description="Name of the armature to follow (default: the avatar's Character field)")
    source_groups: EnumProperty(name="Character skeleton", items=_GROUP_ITEMS,
                                description="Which joint-name preset the character's armature follows")
    mapping: StringProperty(name="Character map", subtype="FILE_PATH", default="",
                            description="JSON file mapping each of the 14 groups to the character's bones "
                                        "(overrides the preset)")

    def execute(self, context):
        avatar = _named_avatar(self, context)
        if avatar is None:
            return _fail(self, f"no avatar named '{self.avatar}'" if self.avatar else "select a Drape avatar")
        source = bpy.data.objects.get(self.source) if self.source else avatar.drape.follow_source
        if self.source and source is None:
            return _fail(self, f"no object named '{self.source}'")
        try:
            joints = follow.follow(avatar, source, _groups(self.mapping, self.source_groups))
        except _EXPECTED as e:
            return _fail(self, e)
        avatar.drape.follow_source = source
        self.report({"INFO"}, f"'{avatar.name}' follows '{source.name}' ({joints} joints)")
        return {"FINISHED"}


class DRAPE_OT_stop_following(bpy.types.Operator):
    """Stop following the character: the avatar's armature moves by its own animation again"""
    bl_idname = "drape.stop_following"
    bl_label = "Stop Following"
    bl_options = {"REGISTER", "UNDO"}
    avatar: _AVATAR_NAME

    def execute(self, context):
        avatar = _named_avatar(self, context)
        if avatar is None:
            return _fail(self, "select a Drape avatar")
        follow.release(avatar)
        return {"FINISHED"}


def _import_menu(self, _context):
    self.layout.operator(DRAPE_OT_import_avatar.bl_idname, text="Drape Avatar (.glb)")
    self.layout.operator(DRAPE_OT_import_rig.bl_idname, text="Rig via Drape (.glb/.gltf)")
    self.layout.operator(DRAPE_OT_import_motion.bl_idname, text="Motion onto Avatar (.bvh)")


_classes = (DRAPE_OT_import_avatar, DRAPE_OT_import_rig, DRAPE_OT_import_motion, DRAPE_OT_bake,
            DRAPE_OT_pack_avatar_file, DRAPE_OT_follow_armature, DRAPE_OT_stop_following)


def register():
    for cls in _classes:
        bpy.utils.register_class(cls)
    bpy.types.TOPBAR_MT_file_import.append(_import_menu)


def unregister():
    bpy.types.TOPBAR_MT_file_import.remove(_import_menu)
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
