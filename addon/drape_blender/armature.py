"""Reading an armature for the core: its rest pose as a Rig, and its evaluated pose over a set
of frames as a world-aligned Motion."""
import numpy as np

from . import axes
from .core import _core


def bone_order(armature_obj):
    """Bones with every parent before its children (the core's requirement)."""
    ordered, seen = [], set()

    def visit(bone):
        ordered.append(bone)
        seen.add(bone.name)
        for child in bone.children:
            visit(child)

    for bone in armature_obj.data.bones:
        if bone.parent is None:
            visit(bone)
    return ordered


def rig_from_armature(armature_obj):
    """The armature's rest pose in rig space (armature space converted to Y up)."""
    bones = bone_order(armature_obj)
    index = {b.name: i for i, b in enumerate(bones)}
    rest = axes.transforms_from_blender(np.array([np.array(b.matrix_local) for b in bones]))
    rotations = np.array([_quaternion(m[:3, :3]) for m in rest])
    parents = np.array([index[b.parent.name] if b.parent else -1 for b in bones], dtype=np.int32)
    return _core.Rig([b.name for b in bones], parents, rotations, rest[:, :3, 3])


def _quaternion(m):
    from mathutils import Matrix
    q = Matrix(m.tolist()).to_quaternion()
    return (q.w, q.x, q.y, q.z)


def _pose_order(armature_obj, bones):
    """Where each of `bones` sits in pose.bones (which foreach_get reads in its own order)."""
    position = {pb.name: i for i, pb in enumerate(armature_obj.pose.bones)}
    return np.array([position[b.name] for b in bones])


def _joint_matrices(local, world, order):
    """(frames, bones, 4, 4) world-space joint transforms in rig axes, from pose.bones' matrices
    as foreach_get reads them (flat, column-major) and the armature's world matrices."""
    local = local.reshape(len(local), -1, 4, 4).transpose(0, 1, 3, 2)[:, order]
    return axes.transforms_from_blender(world[:, None] @ local.astype(np.float64))


def current_motion(armature_eval, rig, frame_time: float):
    """A one-frame Motion of an evaluated armature's pose as it stands (in a render's
    depsgraph: at the frame being rendered)."""
    bones = bone_order(armature_eval.original)
    local = np.empty((1, len(bones) * 16), dtype=np.float32)
    armature_eval.pose.bones.foreach_get("matrix", local[0])
    world = np.array(armature_eval.matrix_world, dtype=np.float64)[None]
    return _core.motion_from_joint_matrices(rig, _joint_matrices(local, world, _pose_order(armature_eval, bones)),
                                            frame_time)


class PoseSampler:
    """Evaluates the scene at given (possibly fractional) frames and records the armature's
    world-space bone transforms, a few frames per call so a modal operator stays responsive.

    While it samples, the meshes this armature deforms are disabled in viewports: nothing the
    armature's pose depends on can depend on them, and skipping their deformation makes each
    frame about three times faster. release() puts them and the current frame back."""

    def __init__(self, scene, armature_obj, frames):
        self.scene, self.armature = scene, armature_obj
        self.frames = np.asarray(frames, dtype=np.float64)
        self.bones = bone_order(armature_obj)
        self.permutation = _pose_order(armature_obj, self.bones)
        self.local = np.empty((len(self.frames), len(self.bones) * 16), dtype=np.float32)
        self.world = np.empty((len(self.frames), 4, 4))
        self.done = 0
        self.frame_before = (scene.frame_current, scene.frame_subframe)
        # Linked objects cannot be changed; they just deform as usual.
        self.hidden = [o for o in scene.objects if o.type == "MESH" and not o.hide_viewport and o.library is None
                       and o.override_library is None and any(
                           m.type == "ARMATURE" and m.object == armature_obj for m in o.modifiers)]

    def sample(self, count: int) -> int:
        """Evaluates up to `count` more frames; returns how many remain."""
        if self.done == 0:
            for obj in self.hidden:
                obj.hide_viewport = True
        end = min(self.done + count, len(self.frames))
        bones = self.armature.pose.bones
        for k in range(self.done, end):
            frame = self.frames[k]
            whole = int(np.floor(frame))
            self.scene.frame_set(whole, subframe=float(frame - whole))
            bones.foreach_get("matrix", self.local[k])
            self.world[k] = self.armature.matrix_world
        self.done = end
        return len(self.frames) - end

    def release(self) -> None:
        for obj in self.hidden:
            try:
                obj.hide_viewport = False
            except ReferenceError:  # deleted while the bake ran
                pass
        self.scene.frame_set(self.frame_before[0], subframe=self.frame_before[1])

    def motion(self, rig, frame_time: float):
        return _core.motion_from_joint_matrices(rig, _joint_matrices(self.local, self.world, self.permutation),
                                                frame_time)
