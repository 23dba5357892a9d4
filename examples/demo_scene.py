"""The Blender half of `make demo`: the shipped Gaussian avatar walks Drape's default motion
through a small set (a floor, a sun, a pillar it passes behind), its latent baked by the
add-on, rendered through the add-on's avatar layer (hidden by the pillar, casting its shadow
on the floor) as frames, and/or the baked shot saved ("render", "save" in the arguments).

The bpy module (5.x) renders the frames; Debian's Blender 3.4 saves the .blend when it is
installed, because Blender opens files of its own and earlier versions only: one saved by 3.4
opens in 3.4 and every later Blender.

    .venv/bin/python examples/demo_scene.py -- '{"zip": ..., "avatar": ..., "motion": ..., "out": ..., "gains": {...}}'
    blender -b --factory-startup --python-exit-code 1 --python examples/demo_scene.py -- '{..., "render": false}'
"""
import json
import math
import os
import sys
import tempfile

a = json.loads(sys.argv[sys.argv.index("--") + 1])
# A private profile, so the demo neither needs nor touches the user's Blender setup.
profile = tempfile.mkdtemp(prefix="drape-demo-profile-")
os.environ.update(BLENDER_USER_RESOURCES=profile, BLENDER_USER_SCRIPTS=os.path.join(profile, "scripts"),
                  BLENDER_USER_CONFIG=os.path.join(profile, "config"))

import bpy  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from stage import add_stage  # noqa: E402

FIRST, LAST, STEP = 40, 256, 4  # the walk forward, the turn and the walk past the pillar

bpy.ops.wm.read_factory_settings(use_empty=True)
if bpy.app.version >= (4, 2, 0):
    bpy.ops.extensions.package_install_files(filepath=a["zip"], repo="user_default", enable_on_install=True)
else:  # a legacy add-on (the caller points BLENDER_USER_SCRIPTS at the private profile)
    import addon_utils
    bpy.ops.preferences.addon_install(filepath=a["zip"], overwrite=True)
    addon_utils.enable("drape_blender", default_set=True)
scene = bpy.context.scene
scene.render.fps, scene.render.fps_base = 30, 1.0
bpy.ops.drape.import_avatar(filepath=a["avatar"])
avatar = bpy.context.view_layer.objects.active
bpy.ops.drape.import_motion(filepath=a["motion"])
for gain, value in a["gains"].items():
    setattr(avatar.drape, gain, value)
avatar.drape.frame_start, avatar.drape.frame_end = scene.frame_start, LAST
bpy.ops.drape.bake(avatar=avatar.name)



def painted(obj, rgb):
    """A diffuse material of colour `rgb` (Cycles reads the node tree, not the viewport colour)."""
    material = bpy.data.materials.new(obj.name)
    material.use_nodes = True
    material.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (*rgb, 1.0)
    obj.data.materials.append(material)


camera = add_stage(scene, 384, 256, world_colour=(0.2, 0.22, 0.25))
scene.objects["Sun"].data.energy = 2.5
painted(scene.objects["Floor"], (0.35, 0.35, 0.33))
camera.data.lens = 38
camera.location = (-3.0, -8.6, 1.5)
aim = bpy.data.objects.new("Camera aim", None)
aim.location = (1.4, -2.6, 0.8)
scene.collection.objects.link(aim)
track = camera.constraints.new("TRACK_TO")  # a constraint: the avatar layer reads the evaluated camera
track.target, track.track_axis, track.up_axis = aim, "TRACK_NEGATIVE_Z", "UP_Y"
bpy.ops.mesh.primitive_cylinder_add(radius=0.22, depth=2.4, location=(0.75, -4.75, 1.2))
pillar = bpy.context.active_object
pillar.name = "Pillar"
painted(pillar, (0.6, 0.3, 0.1))
scene.view_settings.view_transform, scene.view_settings.look = "Standard", "None"
bpy.ops.drape.setup_render()

frames_dir = os.path.join(a["out"], "shot")
scene.frame_start, scene.frame_end, scene.frame_step = FIRST, LAST, STEP
scene.render.filepath = os.path.join(frames_dir, "frame_")
scene.render.image_settings.file_format = "PNG"
if a.get("render", True):
    os.makedirs(frames_dir, exist_ok=True)
    bpy.ops.render.render(animation=True)
blend = None
if a.get("save", True):
    blend = os.path.abspath(os.path.join(a["out"], "drape-demo.blend"))  # 3.4 saves only to absolute paths
    bpy.context.preferences.filepaths.save_version = 0  # no .blend1 beside it
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    bpy.ops.file.make_paths_relative()  # the avatar file and the frames' folder, relative to the .blend
    bpy.ops.wm.save_mainfile()
frames = list(range(FIRST, LAST + 1, STEP))
print(json.dumps({"blend": blend, "blender": bpy.app.version_string, "frames_dir": frames_dir, "frames": frames,
                  "fps": 30 / STEP, "trained": avatar.drape.trained,
                  "heading_deg": math.degrees(camera.matrix_world.to_euler().z)}))
