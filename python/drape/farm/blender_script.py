"""Runs inside Blender (blender -b SHOT.blend --addons drape_blender --python blender_script.py
-- JSON) for a .blend shot's task: the bake through the add-on's operator, saved as a copy of
the shot, or frames through its render_frame operator. Any failure raises, so with
--python-exit-code 1 Blender exits non-zero."""
import json
import os
import sys

import bpy

args = json.loads(sys.argv[sys.argv.index("--") + 1])
if not hasattr(bpy.types.Object, "drape"):
    raise RuntimeError("the Drape add-on is not enabled in this Blender (--addons drape_blender, or DRAPE_BLENDER_ADDON)")
avatars = [o for o in bpy.data.objects if o.drape.is_avatar]
name = args["avatar_object"]
if name:
    avatar = bpy.data.objects.get(name)
    if avatar is None or avatar not in avatars:
        raise RuntimeError(f"the shot has no Drape avatar named '{name}'")
elif len(avatars) == 1:
    avatar = avatars[0]
else:
    raise RuntimeError(f"the shot has {len(avatars)} Drape avatars: give avatar_object")

replacing = sys.modules[bpy.types.DRAPE_OT_bake.__module__.rsplit(".", 1)[0]].core.atomic.replacing  # the add-on's


def save_copy(path: str) -> None:
    """A copy of the open file at `path`, whole or not at all."""
    with replacing(path) as partial:
        bpy.ops.wm.save_as_mainfile(filepath=str(partial), copy=True)


if args["kind"] == "bake":
    # In pieces of `checkpoint` frames: each piece starts on the last one's final frame, so the
    # add-on continues from the keyed state there; after each piece a copy of the file is saved,
    # from which a killed bake is run again (args["resume"]: the open file is that copy).
    s = avatar.drape
    start, end = args["frames"]
    s.stiffness, s.damping, s.pose_response = args["stiffness"], args["damping"], args["pose_response"]
    kind, _, number = args["init"].partition(":")
    s.init = kind.upper()
    if kind == "bank":
        s.bank_row = int(number)
    elif kind == "seed":
        s.seed = int(number)
    if args["resume"]:
        first = int(round(s.baked_end))
        print(f"drape: resumed the bake at frame {first}", flush=True)
    else:
        s.baked_start, s.baked_end = 0.0, -1.0  # no bake: never continue one the shot holds
        first = start
    while True:
        last = min(end, first + args["checkpoint"])
        s.frame_start, s.frame_end = first, last
        bpy.ops.drape.bake(avatar=avatar.name)
        if last == end:
            break
        if os.path.exists(args["checkpoint_json"]):  # the copy changes: until its fingerprint is back, no resume
            os.remove(args["checkpoint_json"])
        save_copy(args["checkpoint_blend"])
        with replacing(args["checkpoint_json"]) as partial:
            partial.write_text(json.dumps({"fingerprint": args["fingerprint"]}))
        first = last
    s.frame_start, s.frame_end = start, end
    save_copy(args["save"])
else:
    bpy.context.scene.render.image_settings.file_format = {"png": "PNG", "exr": "OPEN_EXR"}[args["format"]]
    for frame, path in args["frames"]:
        bpy.ops.drape.render_frame(frame=frame, filepath=path)
