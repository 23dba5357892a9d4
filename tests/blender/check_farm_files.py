"""The avatar file on a farm: stored relative to the .blend, it survives a move of the project
folder; packed (Pack Resources), it bakes with the file gone; Make Paths Relative covers it;
the panel's toggle unpacks it back to its path."""
import os
import shutil

import bpy
import session

a = session.args()
bpy.ops.wm.read_factory_settings(use_empty=True)
addon = session.enable_addon(a["zip"])
root = a["dir"]
project = os.path.join(root, "project")
os.makedirs(os.path.join(project, "avatars"))
shutil.copy(a["example"], os.path.join(project, "avatars", "hero.glb"))
result = {}


def avatar_and_file():
    avatar = next(o for o in bpy.data.objects if o.drape.is_avatar)
    return avatar, avatar.drape.file


def keys(avatar):
    curve = addon.animation.find_fcurve(avatar, '["drape_z"]', 0)
    return len(curve.keyframe_points) if curve else 0


# Saved first, so the import stores the path relative to the .blend as Blender's file browser does.
session.clear_scene()
bpy.ops.wm.save_as_mainfile(filepath=os.path.join(project, "shot.blend"))
bpy.ops.drape.import_avatar(filepath=os.path.join(project, "avatars", "hero.glb"))
bpy.ops.drape.import_motion(filepath=a["clip"])
avatar, image = avatar_and_file()
result["stored"] = image.filepath
bpy.ops.wm.save_mainfile()

moved = os.path.join(root, "moved")
shutil.move(project, moved)
bpy.ops.wm.open_mainfile(filepath=os.path.join(moved, "shot.blend"))
avatar, image = avatar_and_file()
bpy.ops.drape.bake(avatar=avatar.name)
result["moved_bake_keys"] = keys(avatar)

# Pack Resources packs it; the bake reads the packed copy once the file is gone.
bpy.ops.file.pack_all()
result["packed_by_pack_all"] = image.packed_file is not None
bpy.ops.wm.save_mainfile()
os.remove(os.path.join(moved, "avatars", "hero.glb"))
bpy.ops.wm.open_mainfile(filepath=os.path.join(moved, "shot.blend"))
avatar, image = avatar_and_file()
avatar.drape.stiffness = 2.0
bpy.ops.drape.bake(avatar=avatar.name)
result["packed_bake_keys"] = keys(avatar)
# The toggle writes the file back where its path says and reads it from there again.
bpy.ops.drape.pack_avatar_file(avatar=avatar.name)
result["unpacked_written"] = image.packed_file is None and os.path.getsize(
    os.path.join(moved, "avatars", "hero.glb")) == os.path.getsize(a["example"])

# Imported with relative paths switched off, Make Paths Relative makes it relative.
bpy.context.preferences.filepaths.use_relative_paths = False
session.clear_scene()
bpy.data.images.remove(image)
bpy.ops.drape.import_avatar(filepath=os.path.join(moved, "avatars", "hero.glb"))
avatar, image = avatar_and_file()
absolute = image.filepath
bpy.ops.file.make_paths_relative()
result["made_relative"] = [absolute.startswith("//"), image.filepath]

# The Flamenco job type, written into a Manager's scripts folder by the operator (and refused
# for a folder that does not exist).
scripts = os.path.join(root, "flamenco-scripts")
os.makedirs(scripts)
bpy.ops.drape.write_flamenco_job_type(directory=scripts)
result["flamenco_job_type"] = sorted(os.listdir(scripts))
result["flamenco_job_type_same"] = open(os.path.join(scripts, "drape_batch.js")).read() == \
    open(addon.core.flamenco.JOB_TYPE_SCRIPT).read()
result["flamenco_missing_folder"] = session.operator_error(
    lambda: bpy.ops.drape.write_flamenco_job_type(directory=os.path.join(root, "nowhere")))
session.report(result)
