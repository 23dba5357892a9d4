"""A small render stage for Drape's example scenes: a camera, a sun and Cycles on the CPU."""
import math

import bpy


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
