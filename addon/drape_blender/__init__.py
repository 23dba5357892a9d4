"""Drape for Blender: import avatars, rigs and BVH motion, bake the latent dynamics of an
avatar into keyframed custom properties, and render the decoded avatars in the scene's
renders. UI and glue only; the numbers come from Drape's core, shipped inside this add-on
(drape/)."""

bl_info = {
    "name": "Drape",
    "author": "Drape developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "File > Import > Drape Avatar / Rig / Motion; View3D > Sidebar > Drape",
    "description": "Clothed Gaussian avatars whose garments follow learned latent dynamics",
    "category": "Animation",
}

from . import avatar_layer, farm_operators, operators, panel, properties, render_operators, viewport  # noqa: E402

_modules = (properties, operators, render_operators, farm_operators, avatar_layer, viewport, panel)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
