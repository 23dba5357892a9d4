"""Setting a scene up to render its avatars: the layer image, its Alpha Over in the compositor,
and each avatar's template mesh turned into a shadow proxy (posed by the armature like the
avatar, unseen by the camera and by reflections, casting shadows), so the avatar darkens the
floor it stands on. Light falling on the avatar is what its captures had: the Gaussians carry
their colour, the scene's lights and shadows do not change it."""
import bpy

from . import avatar_file, avatar_gaussians, avatar_layer, compositing

_RAYS_OFF = ("visible_camera", "visible_diffuse", "visible_glossy", "visible_transmission", "visible_volume_scatter")
# EEVEE before 4.2 ("EEVEE Legacy") draws every object to the camera whatever its ray visibility.
_SHADOW_ONLY_IGNORED = bpy.app.version < (4, 2, 0)


def shadow_proxy(obj, engine: str) -> str:
    """Makes `obj` cast shadows only; returns a note when the engine cannot do that."""
    for name in _RAYS_OFF:
        setattr(obj, name, False)
    obj.visible_shadow = True
    if _SHADOW_ONLY_IGNORED and engine == "BLENDER_EEVEE":
        obj.hide_render = True
        return (f"'{obj.name}' is hidden from renders: EEVEE before Blender 4.2 cannot draw shadow-only objects, so "
                "the avatar casts no shadow there (Cycles does)")
    obj.hide_render = False
    return ""


def scene_avatars(scene):
    return sorted((o for o in scene.objects if o.drape.is_avatar), key=lambda o: o.name)


def set_up(scene) -> list:
    """Idempotent; returns notes for the user."""
    notes = []
    scene.render.use_compositing = True
    image = avatar_layer.layer_image(scene, create=True)
    if compositing.add_layer(scene, image):
        notes.append("the avatar layer now goes over the render in the compositor")
    for avatar in scene_avatars(scene):
        for mesh in avatar_gaussians.own_meshes(avatar):
            note = shadow_proxy(mesh, scene.render.engine)
            if note:
                notes.append(note)
    return notes


def check_frame(scene, frame: float) -> None:
    """Raises DrapeError when an avatar of the scene cannot be rendered at `frame` (no bake
    there, no file), before any render starts."""
    for avatar in scene_avatars(scene):
        model = avatar_file.model_of(avatar)
        if model.gaussians is not None:
            avatar_gaussians.baked_latent(avatar, frame, model.decoder_latent_dim)
