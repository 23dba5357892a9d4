"""The viewport's Gaussians in Debian's Blender under xvfb-run (llvmpipe OpenGL): drawn where the
avatar stands, hidden behind a cube in front of its legs, redrawn for a new frame and for an
edited z key; redraw times for 16k, 65k and 262k Gaussians; a screenshot for the README; and
F12 in the UI (a render job in its own thread) against the one-frame render call."""
import math
import os
import time

import bpy
import numpy as np
from bpy_extras.view3d_utils import location_3d_to_region_2d
from mathutils import Euler, Vector

import session

a = session.args()
bpy.context.preferences.view.show_splash = False
addon = session.enable_addon(a["zip"])
viewport = addon.viewport
scene = session.clear_scene()
bpy.ops.drape.import_avatar(filepath=a["avatar"])
avatar = bpy.context.view_layer.objects.active
bpy.ops.drape.import_motion(filepath=a["motion"])
bpy.ops.drape.bake(avatar=avatar.name)
bpy.ops.mesh.primitive_cube_add(size=0.4, location=(0.0, -0.8, 0.3))
cube = bpy.context.active_object
scene.frame_set(10)
window = bpy.context.window_manager.windows[0]
view = max((ar for ar in window.screen.areas if ar.type == "VIEW_3D"), key=lambda ar: ar.width * ar.height)
region = next(r for r in view.regions if r.type == "WINDOW")
space = view.spaces[0]
space.shading.type = "SOLID"
space.overlay.show_floor = space.overlay.show_axis_x = space.overlay.show_axis_y = False
r3d = space.region_3d
r3d.view_perspective = "PERSP"
r3d.view_rotation = Euler((math.radians(85), 0, 0)).to_quaternion()
r3d.view_location = (0, 0, 0.9)
r3d.view_distance = 3.5
for obj in bpy.context.view_layer.objects:
    obj.select_set(False)
result = {}


def redraw(times=1):
    with bpy.context.temp_override(window=window, area=view, region=region):
        bpy.ops.wm.redraw_timer(type="DRAW_WIN_SWAP", iterations=times)


def picture(name=None):
    """The 3D view's region as RGB, rows top to bottom (the window kept as `name` in out/)."""
    redraw()
    path = os.path.join(a["out"] if name else bpy.app.tempdir, name or "view.png")
    with bpy.context.temp_override(window=window):
        bpy.ops.screen.screenshot(filepath=path)
    image = bpy.data.images.load(path)
    pixels = np.array(image.pixels[:], dtype=np.float32).reshape(image.size[1], image.size[0], 4)
    bpy.data.images.remove(image)
    return pixels[region.y:region.y + region.height, region.x:region.x + region.width, :3][::-1]


def changed(a_, b_):
    return int((np.abs(a_ - b_).max(axis=2) > 0.02).sum())


def run():
    """Runs the steps, a timer tick at a time where they wait for Blender (they yield seconds)."""
    try:
        delay = next(pending)
        return delay
    except StopIteration:
        pass
    except Exception as e:  # noqa: BLE001 (reported to pytest, then quit)
        import traceback
        traceback.print_exc()
        print("DRAPE-FAILED " + repr(e), flush=True)
    bpy.ops.wm.quit_blender()
    return None


def steps():
    drawn = picture("viewport.png")
    avatar.hide_set(True)
    empty = picture()
    avatar.hide_set(False)
    result["avatar_pixels"] = changed(drawn, empty)
    # The cube's front face, shrunk by a few pixels: there the avatar must not show.
    box = [Vector(c) for c in cube.bound_box]
    front = min(c.y for c in box)  # the face toward the view (which looks along +Y)
    corners = [location_3d_to_region_2d(region, r3d, cube.matrix_world @ c) for c in box if c.y == front]
    xs, ys = [c.x for c in corners], [c.y for c in corners]
    x0, x1 = int(min(xs)) + 4, int(max(xs)) - 4
    y0, y1 = region.height - int(max(ys)) + 4, region.height - int(min(ys)) - 4  # rows from the top
    cube.hide_set(True)
    uncovered = picture()
    cube.hide_set(False)
    result["cube_pixels"] = (x1 - x0) * (y1 - y0)
    result["avatar_behind_cube"] = changed(uncovered[y0:y1, x0:x1], empty[y0:y1, x0:x1])
    result["avatar_shows_through_cube"] = changed(drawn[y0:y1, x0:x1], empty[y0:y1, x0:x1])
    scene.frame_set(20)
    result["frame_change"] = changed(picture(), drawn)
    scene.frame_set(10)
    curves = [addon.animation.find_fcurve(avatar, '["drape_z"]', i) for i in range(16)]
    keys = [next(k for k in c.keyframe_points if abs(k.co[0] - 10) < 1e-3) for c in curves]
    kept = [k.co[1] for k in keys]
    for k in keys:
        k.co[1] += 2.0
    for c in curves:
        c.update()
    result["edited_key"] = changed(picture(), drawn)
    for k, value in zip(keys, kept):
        k.co[1] = value

    # Redraw times: the whole region redrawn, nothing but the Gaussians changing between runs.
    avatar.hide_set(True)
    cube.hide_set(True)
    times = {}
    rng = np.random.default_rng(0)
    for n in (0, 16384, 65536, 262144):
        splats = None
        if n:
            u = rng.uniform(size=(n, 2))
            means = np.c_[0.35 * np.cos(2 * np.pi * u[:, 0]), 0.35 * np.sin(2 * np.pi * u[:, 0]), 1.8 * u[:, 1]]
            splats = viewport.Splats({"means": means.astype(np.float32),
                                      "covariances": np.tile(np.array([4e-4, 0, 0, 4e-4, 0, 4e-4], np.float32), (n, 1)),
                                      "colours": rng.uniform(size=(n, 3)).astype(np.float32),
                                      "opacities": np.full(n, 0.8, np.float32)})
        handle = bpy.types.SpaceView3D.draw_handler_add(
            lambda: splats and splats.draw(bpy.context.region_data.view_matrix,
                                           bpy.context.region_data.perspective_matrix,
                                           (float(bpy.context.region.width), float(bpy.context.region.height))),
            (), "WINDOW", "POST_VIEW")
        redraw(2)
        started = time.perf_counter()
        redraw(10)
        times[n] = (time.perf_counter() - started) / 10 * 1000
        bpy.types.SpaceView3D.draw_handler_remove(handle, "WINDOW")
    result["redraw_ms"] = {str(n): round(t, 1) for n, t in times.items()}
    result["region"] = [region.width, region.height]
    result["renderer"] = __import__("gpu").platform.renderer_get()

    # F12: the same pixels as the one-frame call, the avatar and the cube in front of it.
    avatar.hide_set(False)
    cube.hide_set(False)
    bpy.ops.object.camera_add(location=(0.4, -4.0, 1.0), rotation=(math.radians(88), 0, math.radians(5)))
    scene.camera = bpy.context.active_object
    scene.render.engine = "CYCLES"
    scene.cycles.samples, scene.cycles.use_denoising = 4, False
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 240, 180, 100
    scene.view_settings.view_transform = "Standard"
    scene.frame_set(10)
    bpy.ops.drape.setup_render()
    expected = os.path.join(bpy.app.tempdir, "frame.png")
    bpy.ops.drape.render_frame(frame=10, filepath=expected)
    with bpy.context.temp_override(window=window):
        assert bpy.ops.render.render("INVOKE_DEFAULT") == {"RUNNING_MODAL"}
    yield 0.5
    while bpy.app.is_job_running("RENDER"):
        yield 0.5
    f12 = os.path.join(bpy.app.tempdir, "f12.png")
    bpy.data.images["Render Result"].save_render(f12, scene=scene)
    images = [bpy.data.images.load(p) for p in (expected, f12)]
    first, second = (np.array(im.pixels[:], dtype=np.float32) for im in images)
    result["f12_vs_render_frame"] = float(np.abs(first - second).max() * 255)
    result["f12_mean"] = float(second.mean())
    session.report(result)


pending = steps()
bpy.app.timers.register(run, first_interval=1.0)
