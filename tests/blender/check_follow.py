"""A character's armature drives an avatar: the Quaternius witch, animated by a CMU clip, is
followed by the example avatar's armature through constraints. At sampled frames the avatar's
evaluated pose equals the core's retarget of the witch's evaluated pose; a bake with only the
witch selected equals the core rollout over that retargeted motion; stopping gives the avatar
its own animation back; bad choices are one error each."""
import numpy as np

import bpy
import session

a = session.args()
bpy.ops.wm.read_factory_settings(use_empty=True)
addon = session.enable_addon(a["zip"])
core, drape = addon.drape._core, addon.drape
result = {}

scene = session.clear_scene()
bpy.ops.drape.import_rig(filepath=a["rig"])
witch = bpy.context.view_layer.objects.active
bpy.ops.drape.import_motion(filepath=a["clip"])
bpy.ops.drape.import_avatar(filepath=a["example"])
avatar = bpy.context.view_layer.objects.active
own = avatar.drape.armature
bpy.ops.drape.import_motion(filepath=a["clip"])  # the avatar's own clip, which following sets aside
own_action = own.animation_data.action
scene.frame_start, scene.frame_end = 1, 90
avatar.drape.frame_start, avatar.drape.frame_end = 1, 90

errors = {}
errors["own armature"] = session.operator_error(
    lambda: bpy.ops.drape.follow_armature(avatar=avatar.name, source=own.name))
errors["a mesh"] = session.operator_error(
    lambda: bpy.ops.drape.follow_armature(avatar=avatar.name, source=avatar.drape.mesh.name))
witch.scale = (2.0, 2.0, 2.0)
bpy.context.view_layer.update()
errors["scaled"] = session.operator_error(lambda: bpy.ops.drape.follow_armature(avatar=avatar.name, source=witch.name))
witch.scale = (1.0, 1.0, 1.0)
assert not any(c.name.startswith("Drape") for pb in own.pose.bones for c in pb.constraints), "a refusal left constraints"
result["errors"] = errors

assert bpy.ops.drape.follow_armature(avatar=avatar.name, source=witch.name) == {"FINISHED"}
assert avatar.drape.follows == witch and own.animation_data.action is None and avatar.drape.parked_action == own_action

model = drape.load(a["example"])
dynamics = model.dynamics
witch_rig, own_rig = addon.armature.rig_from_armature(witch), addon.armature.rig_from_armature(own)
sg, tg = drape.joint_groups(witch_rig.joint_names), dynamics.joint_groups_for(own_rig.joint_names)
match = core.match_joints(witch_rig, sg, own_rig, tg)


def evaluated(arm, rig):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    return addon.armature.current_motion(arm.evaluated_get(depsgraph), rig, 1 / 30)


rotation_error, position_error = 0.0, 0.0
for frame in (1, 17, 40, 63, 90):
    scene.frame_set(frame)
    expected = core.retarget(evaluated(witch, witch_rig), sg, own_rig, tg, match)
    actual = evaluated(own, own_rig)
    dot = np.abs((expected.rotations * actual.rotations).sum(-1)).clip(0, 1)
    rotation_error = max(rotation_error, float(2 * np.arccos(dot).max()))
    position_error = max(position_error, float(np.abs(expected.translations - actual.translations).max()))
result["pose"] = {"rotation_rad": rotation_error, "position_m": position_error}

# A bake with only the witch selected bakes the avatar that follows it.
for obj in bpy.context.selected_objects:
    obj.select_set(False)
witch.select_set(True)
bpy.context.view_layer.objects.active = witch
assert bpy.ops.drape.bake() == {"FINISHED"}
frames = np.arange(1, 91)
z = np.stack([addon.animation.read_keys(addon.animation.find_fcurve(avatar, '["drape_z"]', i))[:, 1]
              for i in range(dynamics.latent_dim)], axis=1)
bones = addon.armature.bone_order(witch)
world = []
for f in frames:
    scene.frame_set(int(f))
    world.append([np.array(witch.matrix_world @ witch.pose.bones[b.name].matrix) for b in bones])
witch_motion = core.motion_from_joint_matrices(witch_rig, addon.axes.transforms_from_blender(np.array(world)), 1 / 30)
moved = core.retarget(witch_motion, sg, own_rig, tg, match)
z_core = core.rollout(dynamics.core, dynamics.features(moved), dynamics.z_ref[None].copy())[0][0]
result["bake_vs_core"] = float(np.abs(z - z_core).max())
result["bake_keys"] = len(z)

# While it follows: a clip for the avatar itself is refused, turning the avatar or deleting
# the character makes the bake refuse rather than bake a wrong pose.
bpy.context.view_layer.objects.active = avatar
errors["motion while following"] = session.operator_error(lambda: bpy.ops.drape.import_motion(filepath=a["clip"]))
avatar.rotation_euler = (0.0, 0.0, 0.5)
bpy.context.view_layer.update()
errors["turned"] = session.operator_error(lambda: bpy.ops.drape.bake(avatar=avatar.name))
avatar.rotation_euler = (0.0, 0.0, 0.0)
bpy.context.view_layer.update()
assert bpy.ops.drape.stop_following(avatar=avatar.name) == {"FINISHED"}
result["released"] = (avatar.drape.follows is None and own.animation_data.action == own_action and
                      not any(c.name.startswith("Drape") for pb in own.pose.bones for c in pb.constraints) and
                      all(b.use_inherit_rotation for b in own.data.bones))
# A deleted character: the constraints lose their target, and the bake says so.
assert bpy.ops.drape.follow_armature(avatar=avatar.name, source=witch.name) == {"FINISHED"}
bpy.data.objects.remove(witch)
errors["source deleted"] = session.operator_error(lambda: bpy.ops.drape.bake(avatar=avatar.name))
session.report(result)
