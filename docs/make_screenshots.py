"""Screenshots for the docs, taken in Debian's Blender under xvfb-run (`make screenshots`): the
avatar's panel beside the walking character (in the Properties editor and in the 3D view's
sidebar at its default width), and the Graph Editor with the baked curves.

    xvfb-run -a -s "-screen 0 1600x900x24" blender --factory-startup --enable-event-simulate \
        --python docs/make_screenshots.py \
        -- '{"zip": ..., "example": ..., "clip": ..., "out": "docs/images"}'
"""
import math
import os
import sys

import bpy
from mathutils import Euler

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "blender"))
import session  # noqa: E402

a = session.args()
bpy.context.preferences.view.show_splash = False
addon = session.enable_addon(a["zip"])
session.clear_scene()
bpy.ops.drape.import_avatar(filepath=a["example"])
avatar = bpy.context.view_layer.objects.active
bpy.ops.drape.import_motion(filepath=a["clip"])
bpy.ops.drape.bake(avatar=avatar.name)
scene = bpy.context.scene
scene.frame_set(int((scene.frame_start + scene.frame_end) / 2))
for obj in bpy.context.view_layer.objects:
    obj.select_set(obj == avatar)
bpy.context.view_layer.objects.active = avatar

window = bpy.context.window_manager.windows[0]
screen = window.screen
areas = sorted(screen.areas, key=lambda ar: ar.width * ar.height, reverse=True)
view = next(ar for ar in areas if ar.type == "VIEW_3D")
props = next(ar for ar in areas if ar.type == "PROPERTIES")
props.spaces[0].context = "OBJECT"
region = next(r for r in view.regions if r.type == "WINDOW")
space = view.spaces[0]
space.shading.type = "SOLID"
space.overlay.show_bones = True


def frame_character():
    arm = avatar.drape.armature
    hips = arm.matrix_world @ arm.pose.bones["hips"].head
    r3d = space.region_3d
    r3d.view_perspective = "PERSP"
    r3d.view_rotation = Euler((math.radians(80), 0, math.radians(20))).to_quaternion()
    r3d.view_location = (hips.x, hips.y, hips.z - 0.05)
    r3d.view_distance = 3.0
    # Bring the Drape panel into view in the Properties editor.
    props_region = next(r for r in props.regions if r.type == "WINDOW")
    with bpy.context.temp_override(window=window, area=props, region=props_region):
        for _ in range(6):
            bpy.ops.view2d.scroll_down(page=True)


def shoot(name):
    with bpy.context.temp_override(window=window):
        bpy.ops.screen.screenshot(filepath=os.path.join(a["out"], name))


def open_drape_tab():
    """The sidebar open on its Drape tab (3.4 has no Python access to the tab: Ctrl+wheel over
    the tabs moves to the last one, Drape)."""
    space.show_region_ui = True
    ui = next(r for r in view.regions if r.type == "UI")
    if hasattr(ui, "active_panel_category"):
        ui.active_panel_category = "Drape"
        return
    x, y = ui.x + ui.width - 8, ui.y + ui.height // 2
    window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    for _ in range(4):
        window.event_simulate(type="WHEELDOWNMOUSE", value="PRESS", ctrl=True, x=x, y=y)


def shoot_area(name):
    with bpy.context.temp_override(window=window, area=view):
        bpy.ops.screen.screenshot_area(filepath=os.path.join(a["out"], name))


steps = iter([
    frame_character,
    lambda: shoot("addon-panel.png"),
    open_drape_tab,
    lambda: shoot_area("addon-sidebar.png"),
    lambda: setattr(space, "show_region_ui", False),
    lambda: setattr(view, "type", "GRAPH_EDITOR"),
    lambda: _graph_view_all(),
    lambda: shoot("addon-graph-editor.png"),
    lambda: bpy.ops.wm.quit_blender(),
])


def _graph_view_all():
    region = next(r for r in view.regions if r.type == "WINDOW")
    with bpy.context.temp_override(window=window, area=view, region=region):
        bpy.ops.graph.view_all()


def step():
    try:
        next(steps)()
    except StopIteration:
        return None
    return 1.0


bpy.app.timers.register(step, first_interval=2.0)
