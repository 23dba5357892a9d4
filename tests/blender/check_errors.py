"""Bad input reaches the artist as one operator error naming the problem, with no traceback
and nothing half-written."""
import json
import shutil
import tempfile

import bpy
import session

a = session.args()
bpy.ops.wm.read_factory_settings(use_empty=True)
addon = session.enable_addon(a["zip"])
tmp = tempfile.mkdtemp()
result = {}


def state():
    return (sorted(o.name for o in bpy.data.objects), sorted(x.name for x in bpy.data.actions),
            len(bpy.data.meshes), len(bpy.data.armatures))


def expect_error(name, call, *needles):
    before = state()
    message = session.operator_error(call)
    assert all(n in message for n in needles), f"{name}: '{message}' does not say {needles}"
    assert state() == before, f"{name}: the failed operator changed the scene"
    result[name] = message.strip()


session.clear_scene()
missing = tmp + "/missing.glb"
expect_error("avatar: missing file", lambda: bpy.ops.drape.import_avatar(filepath=missing), "missing.glb", "no such file")
corrupt = tmp + "/corrupt.glb"
shutil.copy(a["example"], corrupt)
with open(corrupt, "r+b") as f:
    f.seek(-1000, 2)
    byte = f.read(1)
    f.seek(-1000, 2)
    f.write(bytes([byte[0] ^ 0x40]))
expect_error("avatar: corrupt file", lambda: bpy.ops.drape.import_avatar(filepath=corrupt), "checksum")
expect_error("avatar: a rig, not an avatar", lambda: bpy.ops.drape.import_avatar(filepath=a["rig"]), "not a Drape avatar")
truncated = tmp + "/truncated.glb"
with open(a["rig"], "rb") as src, open(truncated, "wb") as dst:
    dst.write(src.read()[:5000])
expect_error("rig: truncated file", lambda: bpy.ops.drape.import_rig(filepath=truncated), "truncated.glb")
expect_error("motion: nothing selected", lambda: bpy.ops.drape.import_motion(filepath=a["clip"]), "select")

# A rig missing the bones a group needs: for the motion, and for the bake.
bpy.ops.drape.import_rig(filepath=a["rig"])
arm = bpy.context.view_layer.objects.active
bpy.ops.object.mode_set(mode="EDIT")
for bone in [b for b in arm.data.edit_bones if b.name.startswith("Foot.L")]:
    arm.data.edit_bones.remove(bone)
bpy.ops.object.mode_set(mode="OBJECT")
expect_error("motion: rig without a left foot", lambda: bpy.ops.drape.import_motion(filepath=a["clip"]), "left_foot")
expect_error("motion: missing clip", lambda: bpy.ops.drape.import_motion(filepath=tmp + "/none.bvh"), "no such file")

session.clear_scene()
bpy.ops.drape.import_avatar(filepath=a["example"])
avatar = bpy.context.view_layer.objects.active
bpy.ops.drape.import_motion(filepath=a["clip"])
bpy.ops.drape.bake(avatar=avatar.name)
curve = addon.animation.find_fcurve(avatar, '["drape_z"]', 0)
baked = addon.animation.read_keys(curve).copy()


def bake_unchanged(name, *needles):
    expect_error(name, lambda: bpy.ops.drape.bake(avatar=avatar.name), *needles)
    assert (addon.animation.read_keys(curve) == baked).all(), f"{name}: the earlier bake changed"


s = avatar.drape
s.frame_end = s.frame_start
bake_unchanged("bake: empty frame range", "empty frame range")
s.frame_end = s.frame_start + 20
s.init = "BANK"
bake_unchanged("bake: bank row the model lacks", "latent bank row 0")
s.init = "REST"
s.armature.data.bones["hand.L"].name = "paw"
bake_unchanged("bake: rig without a left hand", "left_wrist")
# An explicit joint map lets the same armature bake.
hand_map = addon.drape._core.group_preset("drape")
hand_map["left_wrist"] = ["paw"]
with open(tmp + "/paw.json", "w") as f:
    json.dump(hand_map, f)
s.joint_map = tmp + "/paw.json"
bpy.ops.drape.bake(avatar=avatar.name)
assert len(addon.animation.read_keys(curve)) == 21
s.joint_map = ""
baked = addon.animation.read_keys(curve).copy()
s.armature.data.bones["paw"].name = "hand.L"
s.file.filepath = corrupt
bake_unchanged("bake: corrupt avatar file", "checksum")
s.file.filepath = missing
bake_unchanged("bake: missing avatar file", "no such file")
expect_error("bake: not an avatar", lambda: bpy.ops.drape.bake(avatar=s.mesh.name + "-nope"), "no object named")

# Explicit maps: one that fits puts the clip on, one naming a missing bone says which.
session.clear_scene()
bpy.ops.drape.import_rig(filepath=a["rig"])
arm = bpy.context.view_layer.objects.active
mapping = addon.drape._core.group_preset("quaternius")
with open(tmp + "/witch.json", "w") as f:
    json.dump(mapping, f)
bpy.ops.drape.import_motion(filepath=a["clip"], mapping=tmp + "/witch.json")
assert arm.animation_data.action is not None
mapping["left_foot"] = ["Paw.L"]
with open(tmp + "/bad.json", "w") as f:
    json.dump(mapping, f)
expect_error("motion: explicit map naming a missing bone",
             lambda: bpy.ops.drape.import_motion(filepath=a["clip"], mapping=tmp + "/bad.json"), "Paw.L")
session.report(result)
