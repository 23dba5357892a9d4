"""A small render stage for Drape's example scenes: a camera, a sun and Cycles on the CPU; and
the picture strips of the docs' sheets (a character's frames side by side, titled rows)."""
import math
import os
import tempfile

import bpy
import numpy as np


def add_stage(scene, width: int, height: int, world_colour=(0.6, 0.65, 0.7), floor: bool = True):
    """Returns the camera; the caller places it."""
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.rotation_euler = (math.radians(50), math.radians(10), math.radians(30))
    scene.collection.objects.link(sun)
    if floor:
        mesh = bpy.data.meshes.new("Floor")
        mesh.from_pydata([(-20, -20, 0), (20, -20, 0), (20, 20, 0), (-20, 20, 0)], [], [(0, 1, 2, 3)])
        scene.collection.objects.link(bpy.data.objects.new("Floor", mesh))
    scene.render.engine = "CYCLES"
    scene.cycles.device, scene.cycles.samples, scene.cycles.use_denoising = "CPU", 8, False
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.world = bpy.data.worlds.new("World")
    scene.world.color = world_colour
    # A new world renders its nodes' Background from Blender 5 on and its colour before: set both,
    # so a .blend saved in 3.4 and opened later looks as it did.
    scene.world.use_nodes = True
    scene.world.node_tree.nodes["Background"].inputs["Color"].default_value = (*world_colour, 1.0)
    return camera


def render_strip(scene, camera, armature, frames) -> np.ndarray:
    """The scene rendered at each frame with the camera 4.2 m in front of the armature's hips,
    the frames side by side (rows top first, RGB)."""
    images = []
    for f in frames:
        scene.frame_set(int(f))
        hips = armature.matrix_world @ next(pb for pb in armature.pose.bones
                                            if pb.name.lower() in ("hips", "pelvis")).head
        camera.location = (hips.x, hips.y - 4.2, 1.0)
        camera.rotation_euler = (math.radians(88), 0, 0)
        with tempfile.TemporaryDirectory() as folder:
            scene.render.filepath = os.path.join(folder, "frame.png")
            bpy.ops.render.render(write_still=True)
            image = bpy.data.images.load(scene.render.filepath)
            px = np.array(image.pixels[:], dtype=np.float32).reshape(image.size[1], image.size[0], 4)[::-1, :, :3]
            bpy.data.images.remove(image)
        images.append(px)
    return np.concatenate(images, 1)


def save_strips(path: str, rows: list, title: str = "", row_height: float = 2.9) -> None:
    """(title, strip) rows one above the other, as a PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(rows), 1, figsize=(10, row_height * len(rows)), squeeze=False)
    for ax, (name, strip) in zip(axes[:, 0], rows):
        ax.imshow(np.clip(strip, 0, 1))
        ax.set_title(name, fontsize=9)
        ax.axis("off")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
