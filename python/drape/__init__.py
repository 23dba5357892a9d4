"""Drape: pose-driven Gaussian avatars whose clothing follows learned latent dynamics.

    import drape
    model = drape.load("examples/drape-example.glb")
    motion = drape.read_bvh("walk.bvh")
    result = model.dynamics.rollout(motion, stiffness=2.0)
    result.z  # (frames, 128)
"""
import numpy as _np

if int(_np.__version__.split(".")[0]) >= 2:
    # Debian's pybind11 2.10 reads NumPy 1.x structures; NumPy 2 would corrupt array strides.
    raise ImportError(f"drape needs NumPy 1.x (the bpy module and Blender 3.4 use it); found NumPy {_np.__version__}")

from .cpu import check_cpu as _check_cpu

_check_cpu()

from . import _core  # noqa: E402 (after the CPU check)
from ._core import GROUP_NAMES, DrapeError, JointGroups, Motion, NonFiniteError, Rig, RigMesh
from .avatar import AvatarModel, Dynamics, Rollout, load
from .motion import joint_groups, pose_features, read_bvh, read_rig, write_bvh
from .rendering import RenderedImage, render_gaussians, render_gaussians_backward, write_image

__version__ = _core.__version__

__all__ = [
    "AvatarModel", "Dynamics", "DrapeError", "GROUP_NAMES", "JointGroups", "Motion", "NonFiniteError", "Rig", "RigMesh",
    "RenderedImage", "Rollout", "joint_groups", "load", "pose_features", "read_bvh", "read_rig", "render_gaussians",
    "render_gaussians_backward", "write_bvh", "write_image",
]
