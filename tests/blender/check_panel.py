"""Every text the Drape panel draws fits the 3D view's sidebar at its default width: the panel
is drawn into a recording layout (in each state: unbaked, baked at another frame rate, following
a character, rendering set up with a failure), and each label, field name and button text is
measured with Blender's own UI font against its share of the row it sits in."""
import bpy
import blf  # after bpy: the bpy module provides it
import session

SIDEBAR = 220  # px: Blender's default sidebar width at UI scale 1
MARGIN = 30    # px: panel and box borders, and a field's own padding
ICON = 20      # px


class Recorder:
    """Stands in for a UILayout: records what would be drawn, in rows that share their width."""

    def __init__(self, width, split=False):
        self.width, self.split, self.items = width, split, []

    def _child(self, split, inset=0):
        child = Recorder(self.width - inset, split)
        self.items.append(child)
        return child

    def row(self, align=False):
        return self._child(True)

    def column(self, align=False):
        return self._child(False)

    def box(self):
        return self._child(False, inset=10)

    def label(self, text="", icon="NONE"):
        self.items.append((text, icon != "NONE"))

    def prop(self, data, prop, text=None, **_):
        rna = data.bl_rna.properties[prop]
        name = rna.name if text is None else text
        if rna.type in {"INT", "FLOAT"} and name:  # the name sits inside the field, beside the value
            name += f": {getattr(data, prop):.3f}" if rna.type == "FLOAT" else f": {getattr(data, prop)}"
        elif rna.type in {"POINTER", "STRING", "ENUM"} and name:
            # A label beside its field gets about a third of the row: what cut "Armature" short.
            self.items.append(Recorder(self.width / 3, split=False))
            self.items[-1].items.append((name, False))
            return
        self.items.append((name, rna.type == "BOOLEAN"))

    def operator(self, idname, text=None, icon="NONE", **_):
        group, name = idname.split(".")
        label = getattr(getattr(bpy.ops, group), name).get_rna_type().name if text is None else text
        self.items.append((label, icon != "NONE"))
        return type("OperatorProperties", (), {})()

    def too_wide(self, measure):
        """(text, needed px, available px) for every text that does not fit."""
        share = self.width / max(1, len(self.items)) if self.split else self.width
        out = []
        for item in self.items:
            if isinstance(item, Recorder):
                item.width = min(item.width, share)
                out += item.too_wide(measure)
            elif item[0]:
                needed = measure(item[0]) + (ICON if item[1] else 0) + MARGIN
                if needed > share:
                    out.append((item[0], round(needed), round(share)))
        return out


a = session.args()
bpy.ops.wm.read_factory_settings(use_empty=True)
addon = session.enable_addon(a["zip"])
if bpy.app.version >= (4, 0, 0):
    blf.size(0, 11 * bpy.context.preferences.view.ui_scale)
else:
    blf.size(0, 11, 72)


def measure(text):
    return blf.dimensions(0, text)[0]


def panel_texts():
    avatar = addon.scene_import.avatar_for(bpy.context.view_layer.objects.active)
    layout = Recorder(SIDEBAR)
    addon.panel.draw_avatar(layout, avatar)
    addon.panel.draw_rendering(layout, bpy.context.scene)
    return layout.too_wide(measure)


scene = session.clear_scene(fps=24)
bpy.ops.drape.import_rig(filepath=a["rig"])
witch = bpy.context.view_layer.objects.active
bpy.ops.drape.import_avatar(filepath=a["example"])
avatar = bpy.context.view_layer.objects.active
bpy.ops.drape.import_motion(filepath=a["clip"])
avatar.drape.init = "BANK"
result = {"unbaked": panel_texts()}
avatar.drape.init = "SEED"
avatar.drape.frame_end = avatar.drape.frame_start + 40
bpy.ops.drape.bake(avatar=avatar.name)
bpy.ops.drape.follow_armature(avatar=avatar.name, source=witch.name)
bpy.ops.drape.setup_render()
addon.avatar_layer.failures.append("frame 300 of avatar 'drape-example' is not baked (the bake covers frames "
                                   "1 to 41); bake the range you render")
result["baked_following_rendering"] = panel_texts()
# Two avatars follow the selected character: the sidebar says to pick one.
bpy.ops.drape.import_avatar(filepath=a["example"])
second = bpy.context.view_layer.objects.active
bpy.ops.drape.follow_armature(avatar=second.name, source=witch.name)
bpy.context.view_layer.objects.active = witch
layout = Recorder(SIDEBAR)
addon.panel.DRAPE_PT_sidebar.draw(type("Panel", (), {"layout": layout})(), bpy.context)
result["two_following"] = layout.too_wide(measure)
result["two_following_lines"] = len(layout.items[0].items)
session.report(result)
