"""Farm set-up from Blender: write Drape's Flamenco job type into a Manager's scripts folder
(batches themselves are planned and submitted with `python3 -m drape batch`, docs/farm.md)."""
import bpy
from bpy.props import StringProperty

from .core import flamenco


class DRAPE_OT_write_flamenco_job_type(bpy.types.Operator):
    """Write Drape's Flamenco job type (drape-batch) into a Flamenco Manager's scripts folder, the
    folder beside flamenco-manager (restart the Manager if the folder is new)"""
    bl_idname = "drape.write_flamenco_job_type"
    bl_label = "Write Flamenco Job Type"
    directory: StringProperty(name="Scripts folder", subtype="DIR_PATH",
                              description="The Flamenco Manager's scripts folder")

    def execute(self, context):
        if not self.directory:
            self.report({"ERROR"}, "give the Flamenco Manager's scripts folder (directory)")
            return {"CANCELLED"}
        try:
            path = flamenco.write_job_type(bpy.path.abspath(self.directory))
        except OSError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"wrote {path}")
        return {"FINISHED"}

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}


_classes = (DRAPE_OT_write_flamenco_job_type,)

register, unregister = bpy.utils.register_classes_factory(_classes)
