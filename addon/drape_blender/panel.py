"""The avatar's panel, in two places: the Drape tab of the 3D view's sidebar and the Object tab
of the Properties editor. It shows the avatar's file, the bake settings and the Bake button,
and the scene's avatar rendering."""
import textwrap

import bpy

from . import avatar_file, avatar_layer, follow, scene_import
from .core import DrapeError


WRAP = 30  # characters of a wrapped line that fit the sidebar at its default width


def wrapped_label(layout, text: str, icon: str):
    """A long message as lines that fit (a sidebar label does not wrap by itself)."""
    col = layout.column(align=True)
    for k, line in enumerate(textwrap.wrap(text, WRAP)):
        col.label(text=line, icon=icon if k == 0 else "BLANK1")


def _labelled(layout, data, prop: str, label: str):
    """A field under its own label, so that neither is cut short in a narrow sidebar."""
    col = layout.column(align=True)
    col.label(text=label)
    col.prop(data, prop, text="")
    return col


def draw_avatar(layout, avatar):
    s = avatar.drape
    layout.label(text=avatar.name, icon="OUTLINER_OB_EMPTY")
    if not s.trained:
        layout.label(text="UNTRAINED model", icon="ERROR")
    if s.file is None:
        layout.label(text="No avatar file", icon="ERROR")
    else:
        col = layout.column(align=True)
        col.label(text=f"File, {avatar_file.describe(s.file)}")
        row = col.row(align=True)
        row.prop(s.file, "filepath", text="")
        packed = s.file.packed_file is not None
        row.operator("drape.pack_avatar_file", text="", icon="PACKAGE" if packed else "UGLYPACKAGE").avatar = avatar.name
    _labelled(layout, s, "armature", "Armature")
    col = layout.column(align=True)
    if follow.is_following(avatar):
        col.label(text=f"Follows {s.follows.name}" if s.follows else "Follows a deleted armature", icon="CON_CHILDOF")
        col.operator("drape.stop_following", icon="X").avatar = avatar.name
    else:
        col.label(text="Follow a character")
        row = col.row(align=True)
        row.prop(s, "follow_source", text="")
        row.operator("drape.follow_armature", text="Follow").avatar = avatar.name

    box = layout.box()
    box.label(text="Bake")
    row = box.row(align=True)
    row.prop(s, "frame_start")
    row.prop(s, "frame_end")
    _labelled(box, s, "joint_map", "Joint map (optional)")
    _labelled(box, s, "init", "Initial state")
    if s.init == "BANK":
        box.prop(s, "bank_row")
    elif s.init == "SEED":
        box.prop(s, "seed")
    col = box.column(align=True)
    col.prop(s, "stiffness")
    col.prop(s, "damping")
    col.prop(s, "pose_response", text="Pose")
    if s.has_bake():
        box.label(text=f"Keys every frame {s.baked_start:g}-{s.baked_end:g}", icon="KEYINGSET")
        if abs(s.baked_step - 1.0) > 1e-6:  # the scene's rate is not the model's: say how the keys were made
            box.label(text=f"(model step {s.baked_step:.3g} frames)")
    box.operator("drape.bake", icon="REC").avatar = avatar.name
    layout.operator("drape.import_motion", text="Import Motion", icon="ARMATURE_DATA")


def draw_rendering(layout, scene):
    box = layout.box()
    box.label(text="Final renders")
    settings = scene.drape_render
    if settings.layer_image is None:
        box.operator("drape.setup_render", icon="RENDER_STILL")
        return
    box.label(text=settings.layer_image.name, icon="IMAGE_DATA")
    box.prop(settings, "samples")
    box.prop(settings, "use_occluders")
    box.operator("drape.setup_render", text="Set Up Again", icon="FILE_REFRESH")
    for failure in avatar_layer.failures[-3:]:
        wrapped_label(box, failure, "ERROR")


def draw_farm(layout):
    box = layout.box()
    box.label(text="Farm")
    box.operator("drape.write_flamenco_job_type", icon="NETWORK_DRIVE")


class DRAPE_PT_sidebar(bpy.types.Panel):
    bl_label = "Drape Avatar"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Drape"

    def draw(self, context):
        try:
            avatar = scene_import.avatar_for(context.active_object)
        except DrapeError as e:  # several avatars follow the selected armature
            wrapped_label(self.layout, str(e), "INFO")
            return
        if avatar is None:
            self.layout.label(text="Select a Drape avatar", icon="INFO")
            self.layout.operator("drape.import_avatar", icon="IMPORT")
            draw_farm(self.layout)
        else:
            draw_avatar(self.layout, avatar)
            draw_rendering(self.layout, context.scene)
            draw_farm(self.layout)


class DRAPE_PT_object(bpy.types.Panel):
    bl_label = "Drape Avatar"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"

    @classmethod
    def poll(cls, context):
        return scene_import.avatar_of(context.object) is not None

    def draw(self, context):
        draw_avatar(self.layout, scene_import.avatar_of(context.object))


_classes = (DRAPE_PT_sidebar, DRAPE_PT_object)

register, unregister = bpy.utils.register_classes_factory(_classes)
