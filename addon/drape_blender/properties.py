"""Settings stored on Blender data (never on the bpy module): an avatar object's file, its
armature and mesh, the bake settings, and the range the last bake covered; a scene's settings
for rendering its avatars."""
import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty, PointerProperty,
                       StringProperty)

from .core import gains

GAIN_HELP = gains.HELP

# The custom property on the avatar object that holds the baked latent, one F-curve per
# dimension; the renderer reads whatever these curves say.
LATENT_PROPERTY = "drape_z"


def _is_armature(_self, obj):
    return obj.type == "ARMATURE"


def _is_foreign_armature(self, obj):
    return obj.type == "ARMATURE" and obj != self.armature


def _is_mesh(_self, obj):
    return obj.type == "MESH"


class DrapeAvatarSettings(bpy.types.PropertyGroup):
    is_avatar: BoolProperty(name="Drape avatar", default=False, options={"HIDDEN"})
    file: PointerProperty(name="Avatar file", type=bpy.types.Image,
                          description="The avatar file (.glb) this avatar comes from, held as an Image datablock so "
                                      "that Blender's relative paths and packing cover it (avatar_file.py)")
    trained: BoolProperty(name="Trained", default=False, options={"HIDDEN"},
                          description="Whether the file's model was trained (read at import)")
    armature: PointerProperty(name="Armature", type=bpy.types.Object, poll=_is_armature,
                              description="The armature whose evaluated pose drives the dynamics")
    mesh: PointerProperty(name="Template mesh", type=bpy.types.Object, poll=_is_mesh)
    follow_source: PointerProperty(name="Character", type=bpy.types.Object, poll=_is_foreign_armature,
                                   description="An armature in the scene for the avatar to follow (then press Follow)")
    follows: PointerProperty(type=bpy.types.Object, options={"HIDDEN"},
                             description="The armature the avatar's armature follows through constraints (follow.py)")
    parked_action: PointerProperty(type=bpy.types.Action, options={"HIDDEN"},
                                   description="The avatar armature's own action, set aside while it follows")
    follow_rotation: FloatVectorProperty(size=4, default=(1.0, 0.0, 0.0, 0.0), options={"HIDDEN"},
                                         description="The avatar armature's world rotation the follow constraints "
                                                     "were built for")

    frame_start: IntProperty(name="Start", default=1, description="First frame of the bake")
    frame_end: IntProperty(name="End", default=250, description="Last frame of the bake")
    init: EnumProperty(
        name="Initial state",
        items=[("REST", "Rest", "Start from the model's reference latent z_ref"),
               ("BANK", "Latent bank", "Start from a row of the model's latent bank"),
               ("SEED", "Seed", "Start from a random latent drawn with a seed")],
        default="REST",
        description="Where the latent starts when the bake does not continue an earlier one")
    joint_map: StringProperty(name="Joint map", subtype="FILE_PATH", default="",
                              description="JSON file mapping each of the 14 joint groups to the armature's bones "
                                          "(default: the model's own groups, or the joint-name presets)")
    bank_row: IntProperty(name="Bank row", default=0, min=0)
    seed: IntProperty(name="Seed", default=0, min=0)
    stiffness: FloatProperty(name="Stiffness", default=1.0, min=0.0, soft_max=4.0, description=GAIN_HELP["stiffness"])
    damping: FloatProperty(name="Damping", default=1.0, min=0.0, soft_max=4.0, description=GAIN_HELP["damping"])
    pose_response: FloatProperty(name="Pose response", default=1.0, min=0.0, soft_max=4.0,
                                 description=GAIN_HELP["pose_response"])

    # What the last bake covered, so a bake of a sub-range can continue from it.
    baked_start: FloatProperty(default=0.0, options={"HIDDEN"})
    baked_end: FloatProperty(default=-1.0, options={"HIDDEN"})
    baked_step: FloatProperty(default=1.0, options={"HIDDEN"}, description="Scene frames per model step")

    def has_bake(self) -> bool:
        return self.baked_end >= self.baked_start

    def init_spec(self) -> str:
        return {"REST": "rest", "BANK": f"bank:{self.bank_row}", "SEED": f"seed:{self.seed}"}[self.init]


class DrapeRenderSettings(bpy.types.PropertyGroup):
    layer_image: PointerProperty(name="Avatar layer", type=bpy.types.Image,
                                 description="The image each final render fills with the scene's avatars, which the "
                                             "compositor lays over the render (set by Set Up Avatar Rendering)")
    samples: IntProperty(name="Samples", default=2, min=1, max=4,
                         description="Rays per pixel side for the avatar layer: meshes in front of an avatar cut it "
                                     "with edges this many times finer than a pixel")
    use_occluders: BoolProperty(name="Hidden by meshes", default=True,
                                description="Hide the avatars where the scene's meshes stand in front of them")


def register():
    bpy.utils.register_class(DrapeAvatarSettings)
    bpy.utils.register_class(DrapeRenderSettings)
    bpy.types.Object.drape = PointerProperty(type=DrapeAvatarSettings)
    bpy.types.Scene.drape_render = PointerProperty(type=DrapeRenderSettings)


def unregister():
    del bpy.types.Scene.drape_render
    del bpy.types.Object.drape
    bpy.utils.unregister_class(DrapeRenderSettings)
    bpy.utils.unregister_class(DrapeAvatarSettings)
