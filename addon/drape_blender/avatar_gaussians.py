"""An avatar's Gaussians at the frame a depsgraph stands at: the pose of its evaluated armature
(constraints, drivers and NLA included) and z from its baked drape_z F-curves at that frame
(hand edits count), decoded and skinned by the core. Frames the bake does not cover are
refused, not guessed."""
import bpy
import numpy as np

from . import animation, armature, avatar_file, follow
from .core import DrapeError, motion as drape_motion
from .properties import LATENT_PROPERTY

def baked_latent(avatar_obj, frame: float, latent_dim: int) -> np.ndarray:
    """z at `frame` as the baked curves give it."""
    s = avatar_obj.drape
    if not s.has_bake():
        raise DrapeError(f"avatar '{avatar_obj.name}' has no baked latents: bake it (Drape > Bake) before rendering")
    if not s.baked_start - 1e-4 <= frame <= s.baked_end + 1e-4:
        raise DrapeError(f"frame {frame:g} of avatar '{avatar_obj.name}' is not baked (the bake covers frames "
                         f"{s.baked_start:g} to {s.baked_end:g}); bake the range you render")
    z = np.empty(latent_dim, dtype=np.float32)
    for i in range(latent_dim):
        curve = animation.find_fcurve(avatar_obj, f'["{LATENT_PROPERTY}"]', i)
        if curve is None:
            raise DrapeError(f"avatar '{avatar_obj.name}': the baked curve {LATENT_PROPERTY}[{i}] is missing; bake again")
        z[i] = curve.evaluate(frame)
    if not np.isfinite(z).all():
        raise DrapeError(f"avatar '{avatar_obj.name}': the baked z at frame {frame:g} is not finite")
    return z


def own_meshes(avatar_obj):
    """The avatar's template mesh and the meshes its armature deforms (an Armature modifier on
    it): what the Gaussians stand in for, so neither occluders of them nor seen by the camera.
    Props merely parented to a bone are the scene's."""
    s = avatar_obj.drape
    meshes = {s.mesh} if s.mesh is not None else set()
    if s.armature is not None:
        meshes.update(o for o in bpy.data.objects if o.type == "MESH" and any(
            m.type == "ARMATURE" and m.object == s.armature for m in o.modifiers))
    return meshes


def evaluated_motion(avatar_obj, depsgraph, model):
    """A one-frame Motion on the avatar file's skeleton: its armature as the depsgraph evaluated it."""
    s = avatar_obj.drape
    if s.armature is None:
        raise DrapeError(f"avatar '{avatar_obj.name}' has no armature")
    follow.check(avatar_obj)
    scale = np.array(s.armature.matrix_world.to_scale())
    if np.abs(scale - 1).max() > 1e-4:
        raise DrapeError(f"avatar '{avatar_obj.name}' is scaled ({', '.join(f'{v:g}' for v in scale)}): Gaussian "
                         "avatars render at the size they were captured; set the scale of the avatar and its "
                         "armature to 1")
    arm = s.armature.evaluated_get(depsgraph)
    # One frame: the decoder's pose input reads rotations and the root, no time differences.
    motion = armature.current_motion(arm, armature.rig_from_armature(s.armature), 1.0 / 30.0)
    return drape_motion.in_joint_order(motion, model.rig.joint_names)


def decode(model, motion, z) -> dict:
    """The frame's world-space Gaussians (rig axes): means, rotations, scales, opacities, sh."""
    g = model.require_gaussians().posed(motion, np.asarray(z, np.float32)[None], count=1)
    return {k: g[k][0] for k in ("means", "rotations", "scales", "opacities", "sh")}


def posed(avatar_obj, depsgraph, frame: float) -> dict:
    """The avatar's Gaussians at the depsgraph's pose and the baked z at `frame`."""
    model = avatar_file.model_of(avatar_obj)
    motion = evaluated_motion(avatar_obj, depsgraph, model)
    return decode(model, motion, baked_latent(avatar_obj, frame, model.decoder_latent_dim))
