"""Any armature in the scene drives an avatar: bone constraints on the avatar's own armature
make it follow a source armature live (its actions, NLA, constraints and drivers, as Blender
evaluates them), the way the core retargets a motion. The core's retarget_plan gives, per
avatar joint, the source joint it follows and the correction between the two rest poses, and
the pelvis's scale; the constraints reproduce retarget() with them:

- a matched joint stops inheriting its parent's rotation and gets a Child Of the source bone,
  rotation only, whose inverse matrix is R_s_rest^-1 · C_j · M_a^-1 (the source bone's rest in
  its armature, the correction in Blender's axes, the avatar armature's world rotation): its
  world rotation becomes the source's rotation relative to rest, times C_j, times its own rest;
- unmatched joints inherit their parent's rotation, as in retarget();
- the root of the pelvis's tree gets a Transformation from the source pelvis's world position,
  scaled about the world origin (the core's pelvis scale).

Everything downstream (the bake, the viewport, renders, the shadow proxy) reads the avatar's
own evaluated armature, so it follows too; the constraints are plain Blender data, and a farm
renders them without running any of this."""
import bpy
import numpy as np
from mathutils import Matrix, Quaternion

from . import armature, avatar_file
from .axes import TO_BLENDER
from .core import DrapeError, _core, motion as drape_motion

CONSTRAINT = "Drape follow"
_REACH = 10.0  # metres the Transformation constraint's linear map spans: it extrapolates past it, and floats lose precision on a wider one


def follow(avatar_obj, source_obj, source_groups=None) -> int:
    """Makes the avatar's armature follow `source_obj`; returns how many joints follow one of
    its bones. source_groups: the source's joints in the 14 groups (None: by name presets; a
    preset name; a JSON path)."""
    s = avatar_obj.drape
    own = s.armature
    if own is None:
        raise DrapeError(f"avatar '{avatar_obj.name}' has no armature")
    if source_obj is None or source_obj.type != "ARMATURE":
        raise DrapeError("choose an armature for the avatar to follow")
    if source_obj == own:
        raise DrapeError(f"'{source_obj.name}' is the avatar's own armature: choose the character's")
    for obj in (own, source_obj):
        scale = np.array(obj.matrix_world.to_scale())
        if np.abs(scale - 1).max() > 1e-4:
            raise DrapeError(f"'{obj.name}' is scaled ({', '.join(f'{v:g}' for v in scale)}): apply its scale first "
                             "(Object › Apply › Scale)")
    model = avatar_file.model_of(avatar_obj)
    target_rig, source_rig = armature.rig_from_armature(own), armature.rig_from_armature(source_obj)
    target_groups = model.require_dynamics().joint_groups_for(
        target_rig.joint_names, bpy.path.abspath(s.joint_map) if s.joint_map else None)  # as the bake groups them
    groups = drape_motion.joint_groups(source_rig.joint_names, source_groups)
    match = _core.match_joints(source_rig, groups, target_rig, target_groups)
    plan = _core.retarget_plan(source_rig, groups, target_rig, target_groups, match)
    mover, pelvis = plan["mover"], plan["target_pelvis"]
    if mover != pelvis and plan["match"][mover] >= 0:
        raise DrapeError(f"the avatar's pelvis '{target_rig.joint_names[pelvis]}' hangs from a joint that turns "
                         "with the source; it cannot follow live")

    release(avatar_obj)
    try:
        _build(avatar_obj, source_obj, own, plan, target_rig, source_rig, mover, pelvis)
    except Exception:
        release(avatar_obj)  # no half-built constraints, the avatar's own action back
        raise
    s.follows = source_obj
    return int((plan["match"] >= 0).sum())


def _build(avatar_obj, source_obj, own, plan, target_rig, source_rig, mover, pelvis):
    _park_own_animation(avatar_obj)
    world = own.matrix_world.to_quaternion()
    avatar_obj.drape.follow_rotation = tuple(world)
    own_rotation = np.array(world.to_matrix())
    for j, name in enumerate(target_rig.joint_names):
        m = int(plan["match"][j])
        if m < 0:
            continue
        source_bone = source_rig.joint_names[m]
        own.data.bones[name].use_inherit_rotation = False
        c = own.pose.bones[name].constraints.new("CHILD_OF")
        c.name, c.target, c.subtarget = CONSTRAINT, source_obj, source_bone
        for axis in "xyz":
            setattr(c, f"use_location_{axis}", False)
            setattr(c, f"use_scale_{axis}", False)
        source_rest = np.array(source_obj.data.bones[source_bone].matrix_local.to_3x3())
        correction = TO_BLENDER @ np.array(Quaternion(plan["corrections"][j]).to_matrix()) @ TO_BLENDER.T
        c.inverse_matrix = Matrix((source_rest.T @ correction @ own_rotation.T).tolist()).to_4x4()
        c.set_inverse_pending = False  # a new Child Of would otherwise take its inverse at the first evaluation

    # The pelvis goes to the source pelvis's world position times the scale; moving the root of
    # its tree when that root is not the pelvis (an unmatched joint, so a fixed offset).
    offset = np.zeros(3)
    if mover != pelvis:
        offset = np.array(own.matrix_world.to_3x3() @ (own.data.bones[target_rig.joint_names[mover]].head_local -
                                                        own.data.bones[target_rig.joint_names[pelvis]].head_local))
    c = own.pose.bones[target_rig.joint_names[mover]].constraints.new("TRANSFORM")
    c.name, c.target, c.subtarget = CONSTRAINT, source_obj, source_rig.joint_names[plan["source_pelvis"]]
    c.target_space = c.owner_space = "WORLD"
    c.map_from = c.map_to = "LOCATION"
    c.mix_mode = "REPLACE"  # not added to where the armature's own pose puts it
    c.use_motion_extrapolate = True
    k = plan["scale"]
    for i, axis in enumerate("xyz"):
        setattr(c, f"from_min_{axis}", -_REACH)
        setattr(c, f"from_max_{axis}", _REACH)
        setattr(c, f"to_min_{axis}", -k * _REACH + offset[i])
        setattr(c, f"to_max_{axis}", k * _REACH + offset[i])


def check(avatar_obj) -> None:
    """Refuses an avatar whose follow constraints no longer hold: the armature it followed is
    gone, or the avatar was turned since Follow (its constraints carry that rotation)."""
    if not is_following(avatar_obj):
        return
    s = avatar_obj.drape
    if s.follows is None:
        raise DrapeError(f"the armature avatar '{avatar_obj.name}' followed is gone: Stop Following, or Follow another")
    turned = s.armature.matrix_world.to_quaternion().rotation_difference(Quaternion(s.follow_rotation)).angle
    if turned > 1e-4:
        raise DrapeError(f"avatar '{avatar_obj.name}' was turned after Follow: press Follow again (it follows in "
                         "world space, wherever its own object stands)")


def release(avatar_obj) -> None:
    """Removes the follow constraints: the avatar's armature moves by its own animation again."""
    s = avatar_obj.drape
    own = s.armature
    if own is not None:
        for pose_bone in own.pose.bones:
            for c in [c for c in pose_bone.constraints if c.name.startswith(CONSTRAINT)]:
                if c.type == "CHILD_OF":
                    own.data.bones[pose_bone.name].use_inherit_rotation = True
                pose_bone.constraints.remove(c)
        if s.parked_action is not None:
            own.animation_data_create().action = s.parked_action
            s.parked_action = None
    s.follows = None


def _park_own_animation(avatar_obj) -> None:
    """The avatar's own action (a clip imported onto it) would add to what it follows: it is
    unassigned (held by the settings, so it stays in the file) for release(), and the pose set
    to rest."""
    s = avatar_obj.drape
    own = s.armature
    anim = own.animation_data
    if anim is not None and anim.action is not None:
        s.parked_action = anim.action
        anim.action = None
    for pose_bone in own.pose.bones:
        pose_bone.rotation_quaternion = (1.0, 0.0, 0.0, 0.0)
        pose_bone.location = (0.0, 0.0, 0.0)
        pose_bone.scale = (1.0, 1.0, 1.0)


def is_following(avatar_obj) -> bool:
    """Whether the avatar's armature carries follow constraints (their source may since have
    been deleted)."""
    own = avatar_obj.drape.armature
    return own is not None and any(c.name.startswith(CONSTRAINT) for pb in own.pose.bones for c in pb.constraints)


def avatars_following(obj) -> list:
    """The avatars that follow armature `obj`."""
    if obj is None or obj.type != "ARMATURE":
        return []
    return [o for o in bpy.data.objects if o.drape.is_avatar and o.drape.follows == obj]
