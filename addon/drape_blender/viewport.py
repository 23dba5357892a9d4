"""The avatars' Gaussians in the 3D viewport (Solid and Material Preview shading), drawn with
Blender's gpu module and the GLSL in shaders/: one quad per Gaussian over its screen-space
footprint, sorted back to front by the core at every redraw, blended over the viewport and
depth-tested against its meshes on the GPU. An avatar is decoded again only when its pose or z
changes (a frame change, an edited key); a frame the bake does not cover shows z_ref. The
viewport shows each Gaussian's base colour (SH degree 0); final renders evaluate every degree.
Background Blender has no viewport, and nothing here runs there."""
import os

import bpy
import numpy as np

from . import avatar_file, avatar_gaussians
from .axes import TO_BLENDER
from .core import DrapeError, _core, scene_layer

SHADER_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "shaders")
TEXTURE_WIDTH = 4096  # texels per row of the data textures (well inside every GPU's limit)
_SH_C0 = 0.28209479177387814

_shader = None
_quads = {}    # Gaussian count -> the batch of that many quads (the last few counts drawn)
_splats = {}   # avatar name -> (what it was decoded from, its Splats)
_reported = set()
_handle = None


def _create_shader():
    import gpu

    info = gpu.types.GPUShaderCreateInfo()
    info.push_constant("MAT4", "view_projection")
    info.push_constant("VEC2", "viewport_size")
    info.push_constant("INT", "texture_width")
    info.sampler(0, "FLOAT_2D", "gaussians")
    info.sampler(1, "FLOAT_2D", "order")
    info.vertex_in(0, "VEC2", "corner")
    info.vertex_in(1, "FLOAT", "slot")
    interface = gpu.types.GPUStageInterfaceInfo("drape_splat_interface")
    interface.smooth("VEC2", "offset")
    interface.flat("VEC3", "conic")
    interface.flat("VEC4", "colour")
    info.vertex_out(interface)
    info.fragment_out(0, "VEC4", "FragColor")
    for stage, name in ((info.vertex_source, "gaussian_splat_vert.glsl"), (info.fragment_source, "gaussian_splat_frag.glsl")):
        with open(os.path.join(SHADER_DIR, name)) as f:
            stage(f.read())
    return gpu.shader.create_from_info(info)


def shader():
    global _shader
    if _shader is None:
        _shader = _create_shader()
    return _shader


def _texture(values: np.ndarray, channels: int):
    """A float texture TEXTURE_WIDTH wide holding `values` (n x channels), zero-padded."""
    import gpu

    rows = max(1, -(-len(values) // TEXTURE_WIDTH))
    flat = np.zeros((rows * TEXTURE_WIDTH, channels), dtype=np.float32)
    flat[: len(values)] = values.reshape(len(values), channels)
    buffer = gpu.types.Buffer("FLOAT", flat.size, flat.reshape(-1))
    return gpu.types.GPUTexture((TEXTURE_WIDTH, rows), format="RGBA32F" if channels == 4 else "R32F", data=buffer)


def _quad_batch(count: int):
    """`count` quads (two triangles each), each vertex knowing its corner and its draw slot."""
    from gpu_extras.batch import batch_for_shader

    if count not in _quads:
        corners = np.tile(np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float32), (count, 1))
        slots = np.repeat(np.arange(count, dtype=np.float32), 4)
        base = 4 * np.arange(count, dtype=np.int32)[:, None]
        indices = (base + np.array([0, 1, 2, 0, 2, 3], dtype=np.int32)).reshape(-1, 3)
        if len(_quads) >= 4:  # a few avatars' sizes stay; a size no longer drawn goes
            del _quads[next(iter(_quads))]
        _quads[count] = batch_for_shader(shader(), "TRIS", {"corner": corners, "slot": slots}, indices=indices)
    return _quads[count]


def viewport_arrays(g: dict) -> dict:
    """Posed Gaussians (rig axes) as the shader reads them, in Blender's world: means,
    covariances (xx xy xz yy yz zz), base colours, opacities."""
    q = np.asarray(g["rotations"], np.float64)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    R = np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                  2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                  2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1).reshape(-1, 3, 3)
    M = TO_BLENDER @ R * np.asarray(g["scales"], np.float64)[:, None, :]  # C R S
    cov = M @ M.transpose(0, 2, 1)
    packed = cov[:, [0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]
    # The viewport blends in scene-linear colour, as final renders composite (avatar_layer.py).
    colour = scene_layer.srgb_to_linear(np.clip(_SH_C0 * np.asarray(g["sh"])[:, 0, :] + 0.5, 0.0, 1.0))
    return {"means": (np.asarray(g["means"], np.float64) @ TO_BLENDER.T).astype(np.float32),
            "covariances": packed.astype(np.float32), "colours": colour.astype(np.float32),
            "opacities": np.asarray(g["opacities"], np.float32).reshape(-1)}


class Splats:
    """One set of Gaussians on the GPU, drawn back to front from any view."""

    def __init__(self, arrays: dict):
        n = len(arrays["opacities"])
        self.means = np.ascontiguousarray(arrays["means"], dtype=np.float32)
        data = np.zeros((n, 4, 4), dtype=np.float32)
        data[:, 0, :3], data[:, 0, 3] = self.means, arrays["opacities"]
        data[:, 1], data[:, 2, :2] = arrays["covariances"][:, :4], arrays["covariances"][:, 4:]
        data[:, 3, :3] = arrays["colours"]
        self.data = _texture(data.reshape(-1, 4), 4)
        self.count = n

    def draw(self, view_matrix, view_projection, size) -> None:
        import gpu

        if not self.count:
            return
        view = np.array(view_matrix, dtype=np.float64)
        forward = -view[2, :3] / np.linalg.norm(view[2, :3])  # the view looks down its -Z
        order = _core.back_to_front(self.means, tuple(float(v) for v in forward)).astype(np.float32)
        order_texture = _texture(order, 1)  # held until the draw has used it
        program = shader()
        program.bind()
        program.uniform_float("view_projection", view_projection)
        program.uniform_float("viewport_size", size)
        program.uniform_int("texture_width", TEXTURE_WIDTH)
        program.uniform_sampler("gaussians", self.data)
        program.uniform_sampler("order", order_texture)
        depth_test, blend = gpu.state.depth_test_get(), gpu.state.blend_get()
        gpu.state.depth_test_set("LESS_EQUAL")
        gpu.state.depth_mask_set(False)
        gpu.state.blend_set("ALPHA_PREMULT")
        _quad_batch(self.count).draw(program)
        gpu.state.blend_set(blend)
        gpu.state.depth_mask_set(True)
        gpu.state.depth_test_set(depth_test)


def _viewport_latent(avatar, frame: float, model) -> np.ndarray:
    """The baked z at the frame, or z_ref where the bake does not reach."""
    try:
        return avatar_gaussians.baked_latent(avatar, frame, model.decoder_latent_dim)
    except DrapeError:
        if model.dynamics is not None:
            return model.dynamics.z_ref
        return np.zeros(model.decoder_latent_dim, dtype=np.float32)


def splats_of(avatar, depsgraph, frame: float):
    """The avatar's Splats at the depsgraph's frame, decoded again only when its input changed."""
    model = avatar_file.model_of(avatar)
    if model.gaussians is None:
        return None
    motion = avatar_gaussians.evaluated_motion(avatar, depsgraph, model)
    z = _viewport_latent(avatar, frame, model)
    key = (model, motion.rotations.tobytes(), motion.translations.tobytes(), z.tobytes())  # holds the model
    cached = _splats.get(avatar.name_full)
    if cached is None or cached[0] != key:
        cached = _splats[avatar.name_full] = (key, Splats(viewport_arrays(avatar_gaussians.decode(model, motion, z))))
    return cached[1]


def draw_avatars() -> None:
    context = bpy.context
    space = context.space_data
    if space is None or space.type != "VIEW_3D" or space.shading.type not in {"SOLID", "MATERIAL"}:
        return
    region, view = context.region, context.region_data
    scene = context.scene
    depsgraph = context.view_layer.depsgraph  # evaluated before any drawing; not re-evaluated here
    for avatar in (o for o in scene.objects if o.drape.is_avatar and o.visible_get()):
        try:
            splats = splats_of(avatar, depsgraph, scene.frame_current + scene.frame_subframe)
        except DrapeError as e:  # shown once in the console; the panel's bake and file fields say the rest
            if (avatar.name, str(e)) not in _reported:
                _reported.add((avatar.name, str(e)))
                print(f"Drape viewport: {e}")
            continue
        if splats is not None:
            splats.draw(view.view_matrix, view.perspective_matrix, (float(region.width), float(region.height)))


def register():
    global _handle
    if not bpy.app.background:
        _handle = bpy.types.SpaceView3D.draw_handler_add(draw_avatars, (), "WINDOW", "POST_VIEW")


def unregister():
    global _handle, _shader
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
        _handle = None
    _splats.clear()
    _quads.clear()
    _shader = None
