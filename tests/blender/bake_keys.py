"""Writes the drape_z keys of a saved shot's avatar to a JSON file; with "frames", bakes that
range first, in one piece and from nothing (the farm's checkpointed bake must match it)."""
import json

import bpy
import session

a = session.args()
addon = session.enable_addon(a["zip"])
bpy.ops.wm.open_mainfile(filepath=a["shot"])
avatar = bpy.data.objects[a["avatar"]]
if "frames" in a:
    s = avatar.drape
    s.baked_start, s.baked_end = 0.0, -1.0
    s.frame_start, s.frame_end = a["frames"]
    s.stiffness = a["stiffness"]
    bpy.ops.drape.bake(avatar=avatar.name)
keys = [addon.animation.read_keys(addon.animation.find_fcurve(avatar, '["drape_z"]', i)).tolist() for i in range(128)]
with open(a["out"], "w") as f:
    json.dump(keys, f)
session.report({"keys": len(keys[0])})
