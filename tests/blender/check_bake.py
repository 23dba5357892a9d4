"""Bake over every given clip on the example avatar and hold the keys against the core rollout
on the same poses; cancel, failure and a sub-range re-bake."""
import numpy as np

import bpy
import session

a = session.args()
bpy.ops.wm.read_factory_settings(use_empty=True)
addon = session.enable_addon(a["zip"])
core, axes, drape = addon.drape._core, addon.axes, addon.drape
D = 128


def keys(avatar, prop):
    """(frames, values (n, D)) of the baked curves."""
    frames, values = None, []
    for i in range(D):
        co = addon.animation.read_keys(addon.animation.find_fcurve(avatar, f'["{prop}"]', i))
        frames = co[:, 0] if frames is None else frames
        assert np.array_equal(frames, co[:, 0]), "curves disagree on their frames"
        values.append(co[:, 1])
    return frames, np.stack(values, axis=1)


def poses(scene, arm, frames):
    """World transforms of every bone at each frame, read through the plain Python API."""
    bones = addon.armature.bone_order(arm)
    out = []
    for f in frames:
        whole = int(np.floor(f))
        scene.frame_set(whole, subframe=float(f - whole))
        out.append([np.array(arm.matrix_world @ arm.pose.bones[b.name].matrix) for b in bones])
    return axes.transforms_from_blender(np.array(out))


def new_avatar():
    scene = session.clear_scene()
    bpy.ops.drape.import_avatar(filepath=a["example"])
    return scene, bpy.context.view_layer.objects.active


model = drape.load(a["example"])
dynamics = model.dynamics
result = {"clips": {}}
for clip in a["clips"]:
    scene, avatar = new_avatar()
    arm = avatar.drape.armature
    bpy.ops.drape.import_motion(filepath=clip)
    assert (avatar.drape.frame_start, avatar.drape.frame_end) == (scene.frame_start, scene.frame_end)
    bpy.ops.drape.bake(avatar=avatar.name)
    frames, z = keys(avatar, "drape_z")
    assert addon.animation.find_fcurve(avatar, '["drape_v"]', 0) is None, "the velocity is z's change, not stored"
    assert np.array_equal(frames, np.arange(scene.frame_start, scene.frame_end + 1)), "keys are not one per frame"
    rig = addon.armature.rig_from_armature(arm)
    motion = core.motion_from_joint_matrices(rig, poses(scene, arm, frames), 1.0 / dynamics.frame_rate)
    features = dynamics.features(motion)
    z_ref, v_ref = core.rollout(dynamics.core, features, dynamics.z_ref[None].copy())
    err = float(np.abs(z - z_ref[0]).max())
    # What lets the bake leave the velocity out: it is z's change over each step.
    assert np.abs(np.diff(z_ref[0], axis=0) - v_ref[0][1:]).max() <= 1e-5
    assert err <= 1e-5, f"{clip}: keyed latents differ from the core rollout by {err}"
    # The armature shows the clip as the core retargets it.
    source = drape.read_bvh(clip).resample(scene.render.fps)
    sg, tg = drape.joint_groups(source), drape.joint_groups(rig.joint_names)
    moved = core.retarget(source, sg, rig, tg, core.match_joints(source, sg, rig, tg))
    dot = np.abs((moved.rotations * motion.rotations).sum(-1)).clip(0, 1)
    angle = float(2 * np.arccos(dot).max())
    assert angle < 1e-3, f"{clip}: the armature's pose is {angle} rad from the retargeted clip"
    result["clips"][clip.rsplit("/", 1)[-1]] = {"frames": len(frames), "max_abs_diff": err, "pose_angle": angle}

# In a 24 fps scene (the model steps at 30) every scene frame of the range gets a key: the
# rollout at the model's steps, interpolated linearly.
scene, avatar = new_avatar()
scene.render.fps = 24
bpy.ops.drape.import_motion(filepath=a["clips"][0])
s = avatar.drape
s.frame_start, s.frame_end = 1, 49
bpy.ops.drape.bake(avatar=avatar.name)
frames, z = keys(avatar, "drape_z")
assert np.array_equal(frames, np.arange(1, 50)), f"24 fps: keys at {frames[:5]}..{frames[-3:]}, not every frame"
step = 24 / dynamics.frame_rate
steps = 1 + step * np.arange(int(np.ceil(48 / step)) + 1)
rig = addon.armature.rig_from_armature(avatar.drape.armature)
motion = core.motion_from_joint_matrices(rig, poses(scene, avatar.drape.armature, steps), 1.0 / dynamics.frame_rate)
z_steps = core.rollout(dynamics.core, dynamics.features(motion), dynamics.z_ref[None].copy())[0][0]
z_expected = np.stack([np.interp(frames, steps, z_steps[:, i]) for i in range(D)], axis=1)
err = float(np.abs(z - z_expected).max())
assert err <= 1e-5, f"24 fps: keys differ from the interpolated rollout by {err}"
result["fps24"] = {"keys": len(frames), "model_steps": len(steps), "max_abs_diff": err}

# Cancel and failure keep the previous bake exactly.
scene, avatar = new_avatar()
bpy.ops.drape.import_motion(filepath=a["clips"][0])
bpy.ops.drape.bake(avatar=avatar.name)
before = keys(avatar, "drape_z")[1], (avatar.drape.baked_start, avatar.drape.baked_end)
s = avatar.drape
s.stiffness = 3.0
job = addon.bake.BakeJob(scene, avatar)
frame = scene.frame_current
job.sample(5)
assert avatar.drape.mesh.hide_viewport, "the deformed mesh should rest while poses are sampled"
job.release()  # what Esc does: drop the job
assert not avatar.drape.mesh.hide_viewport and scene.frame_current == frame
s.pose_response = 1e30  # the latent blows up: the rollout fails with the frame
message = session.operator_error(lambda: bpy.ops.drape.bake(avatar=avatar.name))
assert "non-finite" in message or "not finite" in message, message
after = keys(avatar, "drape_z")[1], (avatar.drape.baked_start, avatar.drape.baked_end)
assert np.array_equal(before[0], after[0]) and before[1] == after[1]
result["failure_message"] = message

# A re-bake of a sub-range continues from the baked state and matches the full bake there.
s.stiffness, s.pose_response = 1.0, 1.0
s.frame_start, s.frame_end = scene.frame_start, scene.frame_end
bpy.ops.drape.bake(avatar=avatar.name)
frames, z_full = keys(avatar, "drape_z")
lo, hi = int(frames[len(frames) // 3]), int(frames[-4])
s.frame_start, s.frame_end = lo, hi
bpy.ops.drape.bake(avatar=avatar.name)
frames2, z_part = keys(avatar, "drape_z")
assert np.array_equal(frames, frames2)
diff = float(np.abs(z_part - z_full).max())
assert diff <= 1e-6, f"the sub-range re-bake differs from the full bake by {diff}"
assert (s.baked_start, s.baked_end) == (frames[0], frames[-1])
# Different gains from there on change only the sub-range.
s.stiffness = 3.0
bpy.ops.drape.bake(avatar=avatar.name)
_, z_gain = keys(avatar, "drape_z")
inside = (frames > lo) & (frames <= hi)
assert np.array_equal(z_gain[~inside], z_full[~inside]) and np.abs(z_gain[inside] - z_full[inside]).max() > 1e-4
result["subrange"] = {"range": [lo, hi], "max_abs_diff": diff}
session.report(result)
