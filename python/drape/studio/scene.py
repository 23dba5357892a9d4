"""The studio inside Blender (run by capture.py in the bpy module; see docs/dataset-format.md).

    python scene.py -- '{"zip": ..., "character": ..., "kind": "avatar"|"rig", "motion": ...,
                         "settings": {...}, "held_out": [ring indices], "out": ...}'

Builds the scene through Drape's add-on (character, BVH motion), fits a skirt pinned at the
waist and simulated by Blender's cloth solver against the body, gives body and skirt patterned
materials, rings the capture volume with cameras plus one fixed frontal camera, each framed to
the whole performance, then steps through the frames in order (the solver needs that),
rendering every camera with Cycles on the CPU and recording the rig's pose and the garment's
vertices.
"""
import importlib
import json
import math
import os
import sys
import tempfile

args = json.loads(sys.argv[sys.argv.index("--") + 1])
profile = tempfile.mkdtemp(prefix="drape-studio-profile-")
os.environ.update(BLENDER_USER_RESOURCES=profile, BLENDER_USER_SCRIPTS=os.path.join(profile, "scripts"),
                  BLENDER_USER_CONFIG=os.path.join(profile, "config"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402
from mathutils import Matrix, Vector  # noqa: E402
from PIL import Image  # noqa: E402

settings = args["settings"]
out = args["out"]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.extensions.package_install_files(filepath=args["zip"], repo="user_default", enable_on_install=True)
addon = sys.modules[next(m for m in sys.modules if m.endswith("drape_blender"))]
drape = addon.drape  # the add-on's own copy of the package, so one compiled core is loaded
axes, core = addon.axes, drape._core
fit_skirt = importlib.import_module(drape.__name__ + ".studio.garment").fit_skirt

scene = bpy.context.scene
scene.render.fps, scene.render.fps_base = 30, 1.0

# The character and its motion, the way an artist brings them in.
if args["kind"] == "avatar":
    bpy.ops.drape.import_avatar(filepath=args["character"])
    arm = bpy.context.view_layer.objects.active.drape.armature
else:
    bpy.ops.drape.import_rig(filepath=args["character"])
    arm = bpy.context.view_layer.objects.active
bodies = [o for o in scene.objects if o.type == "MESH" and o.parent == arm]
bpy.context.view_layer.objects.active = arm
bpy.ops.drape.import_motion(filepath=args["motion"])
if settings["seconds"] is not None:
    scene.frame_end = min(scene.frame_end, scene.frame_start + int(round(settings["seconds"] * 30)))
frames = list(range(scene.frame_start, scene.frame_end + 1))

# The rig's rest pose, and the garment's rest shape (made first: the framing allows for its swing).
rig = addon.armature.rig_from_armature(arm)
source = drape.load(args["character"]).rig if args["kind"] == "avatar" else drape.read_rig(args["character"])
skirt_mesh, pinned = fit_skirt(source)  # the file's rest pose is the armature's
pelvis = int(np.asarray(skirt_mesh.joints)[0, 0])  # the skirt is skinned rigidly to the pelvis
pelvis_rest = np.asarray(source.rest_positions)[pelvis]
# Where the skirt can swing: its rest shape about the pelvis, 1.5 times as wide.
skirt_reach = (np.asarray(skirt_mesh.positions, np.float64) - pelvis_rest) * [1.5, 1.0, 1.5]
character_height = (max(float(np.asarray(m.positions)[:, 1].max()) for m in source.meshes)
                    - min(float(np.asarray(m.positions)[:, 1].min()) for m in source.meshes)) if source.meshes else None


def _vertices(obj):
    """An object's evaluated (deformed) vertices, in Blender's world."""
    evaluated = obj.evaluated_get(depsgraph)
    co = np.empty(3 * len(evaluated.data.vertices))
    evaluated.data.vertices.foreach_get("co", co)
    m = np.array(obj.matrix_world)
    return co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]


def _directions(n=256):
    """n unit vectors spread over the sphere (a Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    y = 1 - 2 * k / n
    r, phi = np.sqrt(1 - y * y), np.pi * (1 + 5 ** 0.5) * k
    return np.stack([r * np.cos(phi), y, r * np.sin(phi)], axis=1)


# Centre the performance in the capture volume (mocap starts wherever the actor stood), and
# gather its extent for the cameras' framing: per frame, the posed body's outermost vertices in
# 256 directions (their hull is the body's, to about a centimetre) and the skirt's reach.
top = arm
while top.parent is not None:
    top = top.parent
root = next(pb for pb in arm.pose.bones if pb.parent is None)  # motion import moves the character by it
pelvis_bone = arm.pose.bones[source.joint_names[pelvis]]
directions = _directions()
depsgraph = bpy.context.evaluated_depsgraph_get()
path, extent_points, pelvis_path = [], [], []
for frame in frames:
    scene.frame_set(frame)
    path.append(np.array(arm.matrix_world @ root.head)[:2])
    pelvis_path.append(np.array(arm.matrix_world @ pelvis_bone.head))
    for body in bodies:
        co = _vertices(body)
        extent_points.append(co[np.unique(np.argmax(co @ directions.T, axis=0))])
shift = np.array([float(np.mean([p[0] for p in path])), float(np.mean([p[1] for p in path])), 0.0])
top.location.x -= shift[0]
top.location.y -= shift[1]
pelvis_path = axes.points_from_blender(np.array(pelvis_path) - shift)
extent_points = [axes.points_from_blender(np.concatenate(extent_points) - shift)] if extent_points else []
extent_points = np.concatenate(extent_points + [(pelvis_path[:, None] + skirt_reach[None]).reshape(-1, 3)])
extent = extent_points.min(axis=0), extent_points.max(axis=0)
target = (extent[0] + extent[1]) / 2  # every camera aims at the performance's centre

# The garment: skinned rigidly to the pelvis, pinned at the waistband, cloth below.
skirt = addon.build.build_mesh(skirt_mesh, source.joint_names, arm, scene.collection)
pin = skirt.vertex_groups.new(name="pin")
pin.add([int(i) for i in pinned], 1.0, "REPLACE")
cloth = skirt.modifiers.new("Cloth", "CLOTH")
c = cloth.settings
c.quality = settings["cloth_quality"]
c.mass = 0.25
c.tension_stiffness = c.compression_stiffness = 12.0
c.shear_stiffness = 6.0
c.bending_stiffness = 0.3
c.air_damping = 1.0
c.vertex_group_mass = "pin"
cloth.collision_settings.use_collision = True
cloth.collision_settings.distance_min = 0.008
# The cloth drops and settles over 1.5 s in the first pose before the capture starts.
PREROLL = 45
cloth.point_cache.frame_start, cloth.point_cache.frame_end = frames[0] - PREROLL, frames[-1]
for body in bodies:
    body.modifiers.new("Collision", "COLLISION")
    body.collision.thickness_outer = 0.01


# Appearance: colours and a fine pattern in UV, so motion shows in the images (the Gaussian
# avatar's colours are anchored on the same UVs). Matte: high roughness, little specular.
def _math(nt, operation, a, b=None, c=None):
    node = nt.nodes.new("ShaderNodeMath")
    node.operation = operation
    for socket, value in zip(node.inputs, (a, b, c)):
        if isinstance(value, (int, float)):
            socket.default_value = value
        elif value is not None:
            nt.links.new(value, socket)
    return node.outputs["Value"]


def _checker(nt, u, v, squares_u, squares_v):
    """1 on the odd squares of a squares_u x squares_v checker over u, v in [0, 1], else 0."""
    return _math(nt, "FLOORED_MODULO", _math(nt, "ADD", _math(nt, "FLOOR", _math(nt, "MULTIPLY", u, squares_u)),
                                             _math(nt, "FLOOR", _math(nt, "MULTIPLY", v, squares_v))), 2.0)


def _pattern_material(name, colour):
    """A matte material whose base colour is colour(nt, u, v) (sockets), with v as the glTF UVs
    run (down the texture), u across."""
    material = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        material.use_nodes = True  # 5.0 materials always have their node tree
    nt = material.node_tree
    bsdf = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    uv = nt.nodes.new("ShaderNodeUVMap")  # the mesh's render UV map
    xyz = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(uv.outputs["UV"], xyz.inputs["Vector"])
    rgb = nt.nodes.new("ShaderNodeCombineColor")
    channels = colour(nt, xyz.outputs["X"], _math(nt, "SUBTRACT", 1.0, xyz.outputs["Y"]))
    for socket, value in zip(rgb.inputs, channels[1:]):
        if isinstance(value, (int, float)):
            socket.default_value = value
        else:
            nt.links.new(value, socket)
    rgb.mode = channels[0]
    nt.links.new(rgb.outputs["Color"], bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = 0.9
    specular = "Specular IOR Level" if "Specular IOR Level" in bsdf.inputs else "Specular"
    bsdf.inputs[specular].default_value = 0.1
    # Ambient light as a glow of the surface's own colour: even on every side, and free of the
    # noise a sky light's occlusion brings at a few samples per pixel.
    emission = "Emission Color" if "Emission Color" in bsdf.inputs else "Emission"
    nt.links.new(rgb.outputs["Color"], bsdf.inputs[emission])
    bsdf.inputs["Emission Strength"].default_value = AMBIENT
    return material


AMBIENT = 0.3  # the emission strength that stands in for ambient light
SUN = 2.0      # W/m^2: a white surface facing it reflects 2/pi
BODY_CELLS = (6, 4)  # character.py's atlas: each body part one cell, its UVs in the middle 90%


def _body_colour(nt, u, v):
    """Per atlas cell (body part) a hue, golden-ratio spaced in [0.15, 0.85] (no reds: those
    are the skirt's); over the cell a light/dark checker of 8 squares around, 6 along."""
    cu, cv = (_math(nt, "FLOOR", _math(nt, "MULTIPLY", x, n)) for x, n in zip((u, v), BODY_CELLS))
    cell = _math(nt, "MULTIPLY_ADD", cv, float(BODY_CELLS[0]), cu)
    hue = _math(nt, "MULTIPLY_ADD", _math(nt, "FRACT", _math(nt, "MULTIPLY", cell, 0.618034)), 0.7, 0.15)
    lu, lv = (_math(nt, "MULTIPLY_ADD", _math(nt, "FRACT", _math(nt, "MULTIPLY", x, n)), 1 / 0.9, -0.05 / 0.9)
              for x, n in zip((u, v), BODY_CELLS))
    value = _math(nt, "MULTIPLY_ADD", _checker(nt, lu, lv, 8.0, 6.0), -0.55, 0.8)
    return "HSV", hue, 0.6, value


SKIRT_LIGHT, SKIRT_DARK = (0.85, 0.8, 0.7), (0.7, 0.03, 0.04)


def _skirt_colour(nt, u, v):
    """A cream and red checker: 20 squares around (10 cycles), 6 down (3)."""
    odd = _checker(nt, u, v, 20.0, 6.0)
    return ("RGB", *(_math(nt, "MULTIPLY_ADD", odd, d - a, a) for a, d in zip(SKIRT_LIGHT, SKIRT_DARK)))


def _close_uv_seams(mesh, cells_u=1, margin=0.0):
    """Per-vertex UVs cannot open a tube: the triangles that close it (and the caps' fans) run
    back across the whole of its u range. Moves their low corners up by one range, so a pattern
    periodic in u carries on across the seam. The tubes' u ranges are cells_u cells of u, each
    used between margin and 1 - margin."""
    layer = mesh.uv_layers[0]
    uv = np.empty(2 * len(mesh.loops))
    layer.data.foreach_get("uv", uv)
    uv = uv.reshape(-1, 2)
    local = uv[:, 0] * cells_u - np.floor(uv[:, 0] * cells_u)
    starts = np.empty(len(mesh.polygons), dtype=np.int64)
    mesh.polygons.foreach_get("loop_start", starts)
    span = np.maximum.reduceat(local, starts) - np.minimum.reduceat(local, starts)
    polygon = np.repeat(np.arange(len(starts)), np.diff(np.append(starts, len(local))))
    wrap = (span[polygon] > 0.6) & (local < 0.5)
    uv[wrap, 0] += (1 - 2 * margin) / cells_u
    layer.data.foreach_set("uv", uv.reshape(-1))
    mesh.update()


def _is_drape_atlas(mesh):
    """Whether the UVs are character.py's: every face inside one cell's middle 90%."""
    uv = np.empty(2 * len(mesh.loops))
    mesh.uv_layers[0].data.foreach_get("uv", uv)
    uv = uv.reshape(-1, 2) * BODY_CELLS
    cell, local = np.floor(uv), uv - np.floor(uv)
    starts = np.empty(len(mesh.polygons), dtype=np.int64)
    mesh.polygons.foreach_get("loop_start", starts)
    one_cell = all((np.maximum.reduceat(cell[:, i], starts) == np.minimum.reduceat(cell[:, i], starts)).all()
                   for i in range(2))
    return bool(len(starts)) and one_cell and bool(((local > 0.049) & (local < 0.951)).all())


# A body without materials (Drape's character; imported rigs that bring none) gets the body
# pattern where it has UVs; materials a rig brings stay.
body_material = None
for body in bodies:
    if any(slot.material for slot in body.material_slots) or not body.data.uv_layers:
        continue
    if body_material is None:
        body_material = _pattern_material("drape-body", _body_colour)
    if _is_drape_atlas(body.data):
        _close_uv_seams(body.data, BODY_CELLS[0], 0.05)
    body.data.materials.append(body_material)
skirt_material = _pattern_material("drape-skirt", _skirt_colour)
_close_uv_seams(skirt.data)
skirt.data.materials.append(skirt_material)

# Cameras, placed in Drape's world (Y up) and converted once; each framed so that the whole
# performance (extent_points) plus the margin just fits its image.
placements = [("frontal", np.array([0.0, settings["ring_height"], settings["ring_radius"]]), False)]
held_out = set(args.get("held_out", []))
for k in range(settings["cameras"]):
    a = 2 * math.pi * (k + 0.5) / settings["cameras"]
    height = settings["ring_height"]
    if settings.get("ring_height_alt") is not None and k % 2:
        height = settings["ring_height_alt"]
    placements.append((f"ring{k:02d}", np.array([settings["ring_radius"] * math.sin(a), height,
                                                  settings["ring_radius"] * math.cos(a)]), k in held_out))
W = H = settings["resolution"]
margin = settings.get("frame_margin", 0.08)
cameras, records = [], []
to_blender = np.eye(4)
to_blender[:3, :3] = axes.TO_BLENDER
flip = np.diag([1.0, -1.0, -1.0, 1.0])  # Blender's camera looks down -Z with +Y up; OpenCV's down +Z, +Y down
for name, position, held in placements:
    data = bpy.data.cameras.new(name)
    data.sensor_width, data.sensor_fit = 36.0, "HORIZONTAL"
    obj = bpy.data.objects.new(name, data)
    scene.collection.objects.link(obj)
    p = Vector(axes.points_to_blender(position))
    direction = Vector(axes.points_to_blender(target)) - p
    obj.matrix_world = Matrix.Translation(p) @ direction.to_track_quat("-Z", "Y").to_matrix().to_4x4()
    cameras.append(obj)
    world_to_camera = flip @ np.linalg.inv(np.array(obj.matrix_world)) @ to_blender
    seen = extent_points @ world_to_camera[:3, :3].T + world_to_camera[:3, 3]
    if seen[:, 2].min() < 0.05:
        raise RuntimeError(f"camera {name} is inside the performance (ring radius {settings['ring_radius']} m): "
                           "the character comes within 5 cm of it or passes behind it")
    if settings.get("focal_mm") is not None:
        data.lens = settings["focal_mm"]
    else:  # the widest ray to the performance, widened by the margin, meets the image's edge
        reach = max(np.abs(seen[:, 0] / seen[:, 2]).max() / (W / 2), np.abs(seen[:, 1] / seen[:, 2]).max() / (H / 2))
        data.lens = 36.0 / W / ((1 + margin) * reach)
    f = data.lens / 36.0 * W  # from the lens Blender keeps (float32), so K is the projection rendered
    records.append({"name": name, "frontal": name == "frontal", "held_out": held, "width": W, "height": H,
                    "K": [[f, 0.0, W / 2], [0.0, f, H / 2], [0.0, 0.0, 1.0]],
                    "world_to_camera": world_to_camera.tolist()})
    for folder in ("images", "masks"):
        os.makedirs(os.path.join(out, folder, name), exist_ok=True)
framing = {"mode": "fixed" if settings.get("focal_mm") is not None else "auto", "margin": margin,
           "centre": [round(float(x), 4) for x in target],
           "extent_min": [round(float(x), 4) for x in extent[0]], "extent_max": [round(float(x), 4) for x in extent[1]],
           "character_height": None if character_height is None else round(character_height, 4),
           "focal_mm": [round(min(c.data.lens for c in cameras), 3), round(max(c.data.lens for c in cameras), 3)]}

scene.render.engine = "CYCLES"
scene.cycles.device, scene.cycles.samples, scene.cycles.seed = "CPU", settings["samples"], 0
scene.cycles.use_denoising = False
scene.render.film_transparent = True
scene.render.use_persistent_data = True  # only the camera changes between a frame's renders (same images)
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = W, H, 100
scene.render.image_settings.file_format, scene.render.image_settings.color_mode = "PNG", "RGBA"
scene.view_settings.view_transform, scene.view_settings.look = "Standard", "None"  # plain sRGB, no tone curve
scene.view_settings.exposure, scene.view_settings.gamma = 0.0, 1.0
# Direct light only, from one sun (the materials' glow is the ambient light): sharp, clean
# images at a few samples per pixel.
c = scene.cycles
c.max_bounces = c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = c.volume_bounces = 0
c.transparent_max_bounces = 8
c.caustics_reflective = c.caustics_refractive = False
scene.world = bpy.data.worlds.new("World")
scene.world.color = (0.0, 0.0, 0.0)
if scene.world.node_tree is not None:  # Blender 5's worlds always render their nodes, not .color
    background = next(n for n in scene.world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    background.inputs["Strength"].default_value = 0.0
sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
sun.data.energy = SUN
sun.rotation_euler = (math.radians(45), math.radians(15), math.radians(35))
scene.collection.objects.link(sun)

# Frames in order: the cloth solver steps from one to the next.
BORDER_PAD = 4  # pixels around the character's box: the pixel filter's reach (1.5 px) and more
bones = addon.armature.bone_order(arm)
bone_matrices, garment = [], []
render_path = os.path.join(tempfile.mkdtemp(), "render.png")
depsgraph = bpy.context.evaluated_depsgraph_get()
for frame in range(frames[0] - PREROLL, frames[0]):
    scene.frame_set(frame)
for index, frame in enumerate(frames):
    scene.frame_set(frame)
    world = np.array(arm.matrix_world)
    bone_matrices.append([world @ np.array(arm.pose.bones[b.name].matrix) for b in bones])
    garment.append(axes.points_from_blender(_vertices(skirt)))
    # Each camera renders only the box around the character (padded for the pixel filter): the
    # pixels outside would be empty anyway, and on the CPU they cost as much as the character's.
    shown = np.concatenate([axes.points_from_blender(_vertices(o)) for o in bodies] + [garment[-1]])
    for cam, record in zip(cameras, records):
        scene.camera = cam
        scene.render.filepath = render_path
        w2c, K = np.array(record["world_to_camera"]), np.array(record["K"])
        uv = (shown @ w2c[:3, :3].T + w2c[:3, 3]) @ K.T
        uv = uv[:, :2] / uv[:, 2:3]
        lo, hi = np.clip(uv.min(axis=0) - BORDER_PAD, 0, [W, H]), np.clip(uv.max(axis=0) + BORDER_PAD, 0, [W, H])
        scene.render.use_border, scene.render.use_crop_to_border = True, False
        scene.render.border_min_x, scene.render.border_max_x = lo[0] / W, hi[0] / W
        scene.render.border_min_y, scene.render.border_max_y = 1 - hi[1] / H, 1 - lo[1] / H  # Blender's y runs up
        bpy.ops.render.render(write_still=True)
        rgba = np.asarray(Image.open(render_path).convert("RGBA"))
        name = f"{index:06d}.png"
        over_black = (rgba[..., :3].astype(np.uint16) * rgba[..., 3:] + 127) // 255  # composited over black
        Image.fromarray(over_black.astype(np.uint8)).save(os.path.join(out, "images", cam.name, name))
        Image.fromarray(np.where(rgba[..., 3] >= 128, 255, 0).astype(np.uint8)).save(os.path.join(out, "masks", cam.name, name))
    print(f"DRAPE-PROGRESS {index + 1} {len(frames)}", flush=True)

matrices = axes.transforms_from_blender(np.array(bone_matrices))
motion = core.motion_from_joint_matrices(rig, matrices, 1.0 / 30)
np.savez_compressed(os.path.join(out, "poses.npz"), joint_names=np.array(rig.joint_names), parents=rig.parents,
                    rotations=motion.rotations, translations=motion.translations, offsets=motion.offsets,
                    joint_positions=matrices[:, :, :3, 3], frame_time=1.0 / 30)
np.savez_compressed(os.path.join(out, "garment.npz"), vertices=np.array(garment, dtype=np.float32),
                    triangles=np.asarray(skirt_mesh.triangles), pinned=pinned)
with open(os.path.join(out, "cameras.json"), "w") as f:
    json.dump({"convention": "OpenCV: x right, y down, z forward; world = Drape rig space (Y up, metres); "
                             "pixel centres at +0.5", "cameras": records}, f, indent=1)
# How often the frontal camera (the latents' source) sees the pelvis.
frontal = records[0]
pelvis_path = matrices[:, [j for j in range(len(rig.joint_names)) if rig.parents[j] < 0][0], :3, 3]
cam_points = pelvis_path @ np.array(frontal["world_to_camera"])[:3, :3].T + np.array(frontal["world_to_camera"])[:3, 3]
uv = cam_points @ np.array(frontal["K"]).T
uv = uv[:, :2] / uv[:, 2:3]
visible = float(np.mean((cam_points[:, 2] > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < W) & (uv[:, 1] >= 0) & (uv[:, 1] < H)))
print("DRAPE-DONE " + json.dumps({"frames": len(frames), "cameras": len(cameras), "frontal_coverage": visible,
                                  "framing": framing}),
      flush=True)
