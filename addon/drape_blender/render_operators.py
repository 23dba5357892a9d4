"""Operators for rendering avatars in scenes: set a scene up (layer, compositor, shadow
proxies), and render one frame to a file (for scripts and farms). F12 and `blender -b -a` need
no operator: the avatar layer follows every render once the scene is set up."""
import os

import bpy
from bpy.props import IntProperty, StringProperty

from . import avatar_layer, render_setup
from .core import DrapeError, atomic

_EXPECTED = (DrapeError, OSError, ValueError, RuntimeError)


class DRAPE_OT_setup_render(bpy.types.Operator):
    """Render this scene's Drape avatars in its final renders: add the avatar layer over the render
    in the compositor (the existing nodes stay) and make each avatar's template mesh a shadow proxy"""
    bl_idname = "drape.setup_render"
    bl_label = "Set Up Avatar Rendering"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        try:
            notes = render_setup.set_up(context.scene)
        except _EXPECTED as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        for note in notes:
            self.report({"INFO"}, note)
        return {"FINISHED"}


class DRAPE_OT_render_frame(bpy.types.Operator):
    """Render one frame of the scene, its avatars included, to an image file (the scene's output
    format)"""
    bl_idname = "drape.render_frame"
    bl_label = "Render Frame with Avatars"
    frame: IntProperty(name="Frame", description="The frame to render")
    filepath: StringProperty(name="File", subtype="FILE_PATH", description="The image to write")

    def execute(self, context):
        scene = context.scene
        if not self.filepath:
            self.report({"ERROR"}, "give the file to write (filepath)")
            return {"CANCELLED"}
        path = bpy.path.abspath(self.filepath)
        before = (scene.frame_current, scene.frame_subframe)
        try:
            if scene.drape_render.layer_image is None:
                render_setup.set_up(scene)
            render_setup.check_frame(scene, float(self.frame))
            os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
            scene.frame_set(self.frame)
            bpy.ops.render.render()
            if avatar_layer.failures:  # the frame rendered without its avatars: write nothing
                raise DrapeError(avatar_layer.failures[-1])
            with atomic.replacing(path) as partial:
                bpy.data.images["Render Result"].save_render(str(partial), scene=scene)
        except _EXPECTED as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        finally:
            scene.frame_set(before[0], subframe=before[1])
        self.report({"INFO"}, f"wrote {path}")
        return {"FINISHED"}


_classes = (DRAPE_OT_setup_render, DRAPE_OT_render_frame)

register, unregister = bpy.utils.register_classes_factory(_classes)
