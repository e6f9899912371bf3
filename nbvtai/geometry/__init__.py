"""Host-side geometry in numpy and Open3D: meshes, camera model, BVH, sampling, voxels, distance fields."""

from nbvtai.geometry.camera import backproject, camera_basis, focal_length_px, look_at_pose, pixel_directions
from nbvtai.geometry.mesh import Mesh, MeshError, clean, load_mesh, normalize

__all__ = [
    "Mesh",
    "MeshError",
    "backproject",
    "camera_basis",
    "clean",
    "focal_length_px",
    "load_mesh",
    "look_at_pose",
    "normalize",
    "pixel_directions",
]
