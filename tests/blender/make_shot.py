"""Writes a shot for the batch bake: the example avatar walking, saved unbaked; with "camera",
also a camera on it and small, quick Cycles renders (for the farm's render tasks)."""
import bpy
import session

a = session.args()
bpy.ops.wm.read_factory_settings(use_empty=True)
session.enable_addon(a["zip"])
session.clear_scene()
bpy.ops.drape.import_avatar(filepath=a["example"])
avatar = bpy.context.view_layer.objects.active
bpy.ops.drape.import_motion(filepath=a["clip"])
if a.get("camera"):
    scene = bpy.context.scene
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    camera.location, camera.rotation_euler = (0.0, -4.5, 1.0), (1.5708, 0.0, 0.0)
    scene.camera = camera
    scene.render.engine = "CYCLES"
    scene.cycles.samples, scene.cycles.use_denoising = 1, False
    scene.render.resolution_x = scene.render.resolution_y = 48
    scene.render.resolution_percentage = 100
bpy.ops.wm.save_as_mainfile(filepath=a["shot"])
session.report({"avatar": avatar.name, "frames": [avatar.drape.frame_start, avatar.drape.frame_end]})
