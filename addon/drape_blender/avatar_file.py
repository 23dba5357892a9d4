"""Where an avatar's file lives, and its model read once per change.

Blender has no datablock for an arbitrary file, so the avatar file is held by an Image
datablock of source FILE: the one kind whose path Blender's own tools handle (File › External
Data › Make Paths Relative, Pack Resources, Report Missing Files, and the path remapping of Save
As) and whose packed data is the file's bytes as they are. Drape never asks Blender to decode it
as a picture. A packed file is read from a copy in the temporary folder, named by its content."""
import hashlib
import os
import tempfile

import bpy

from .core import DrapeError, atomic, avatar as drape_avatar

_models = {}  # where the file is -> (its modification time, or its packed block and size; AvatarModel)


def image_for(path: str):
    """The datablock holding the avatar file at `path`: relative to the .blend (`//`) when the
    .blend is saved and the preferences ask for relative paths, as Blender's file browser does."""
    image = bpy.data.images.load(path, check_existing=True)
    if bpy.data.filepath and bpy.context.preferences.filepaths.use_relative_paths:
        try:
            image.filepath = bpy.path.relpath(image.filepath)
        except ValueError:  # another drive: stays absolute
            pass
    return image


def describe(image) -> str:
    """How the file is stored, for the panel."""
    if image.packed_file is not None:
        return "packed into the .blend"
    return "relative to the .blend" if image.filepath.startswith("//") else "absolute path"


def _packed_copy(image) -> str:
    data = image.packed_file.data
    folder = os.path.join(tempfile.gettempdir(), "drape-packed")
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, hashlib.sha256(data).hexdigest()[:32] + ".glb")
    if not os.path.exists(path):
        with atomic.replacing(path) as partial:
            partial.write_bytes(data)
    return path


def model_of(avatar_obj):
    """The model in the avatar's file (read again only when the file changes)."""
    image = avatar_obj.drape.file
    if image is None:
        raise DrapeError(f"avatar '{avatar_obj.name}' has no avatar file set")
    if image.packed_file is not None:  # a new packed file (a repack) is a new block in memory
        key, stamp = ("packed", image.name_full), (image.packed_file.as_pointer(), image.packed_file.size)
        cached = _models.get(key)
        if cached is None or cached[0] != stamp:
            cached = _models[key] = (stamp, drape_avatar.load(_packed_copy(image)))
        return cached[1]
    path = bpy.path.abspath(image.filepath, library=image.library)
    try:
        stamp = os.stat(path).st_mtime_ns
    except FileNotFoundError:
        raise DrapeError(f"avatar '{avatar_obj.name}': no such file {path} (File › External Data › "
                         "Report Missing Files lists what a .blend misses)") from None
    except OSError as e:
        raise DrapeError(f"avatar '{avatar_obj.name}': cannot read {path} ({e.strerror})") from None
    cached = _models.get(path)
    if cached is None or cached[0] != stamp:
        cached = _models[path] = (stamp, drape_avatar.load(path))
    return cached[1]
