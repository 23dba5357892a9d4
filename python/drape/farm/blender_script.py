"""Runs inside Blender (blender -b SHOT.blend --addons drape_blender --python blender_script.py
-- JSON) for a .blend shot's task: the bake through the add-on's operator, saved as a copy of
the shot, or frames through its render_frame operator. Any failure raises, so with
--python-exit-code 1 Blender exits non-zero."""
import json
import sys

import bpy

args = json.loads(sys.argv[sys.argv.index("--") + 1])
if not hasattr(bpy.types.Object, "drape"):
    raise RuntimeError("drape: error: the Drape add-on is not enabled in this Blender (--addons drape_blender)")
avatars = [o for o in bpy.data.objects if o.drape.is_avatar]
name = args["avatar_object"]
if name:
    avatar = bpy.data.objects.get(name)
    if avatar is None or avatar not in avatars:
        raise RuntimeError(f"drape: error: the shot has no Drape avatar named '{name}'")
elif len(avatars) == 1:
    avatar = avatars[0]
else:
    raise RuntimeError(f"drape: error: the shot has {len(avatars)} Drape avatars: give avatar_object")

if args["kind"] == "bake":
    s = avatar.drape
    s.frame_start, s.frame_end = args["frames"]
    s.stiffness, s.damping, s.pose_response = args["stiffness"], args["damping"], args["pose_response"]
    kind, _, number = args["init"].partition(":")
    s.init = kind.upper()
    if kind == "bank":
        s.bank_row = int(number)
    elif kind == "seed":
        s.seed = int(number)
    bpy.ops.drape.bake(avatar=avatar.name)
    bpy.ops.wm.save_as_mainfile(filepath=args["save"], copy=True)
else:
    bpy.context.scene.render.image_settings.file_format = {"png": "PNG", "exr": "OPEN_EXR"}[args["format"]]
    for frame, path in args["frames"]:
        bpy.ops.drape.render_frame(frame=frame, filepath=path)
