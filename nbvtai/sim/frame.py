"""The rendered frame as the occupancy grid and the coverage tracker consume it.

A frame is the dict that ``Renderer.render(poses, scene_ids)`` returns. The consumers here read

- ``frame["depth"]``: (N, A, H, W) float32 z-depth in metres along the optical axis, 0 = no hit;
- ``frame["hit_kind"]``: (N, A, H, W) uint8, :data:`HIT_SKY` (0), :data:`HIT_GROUND` (1) or
  :data:`HIT_BUILDING` (2), defined here for the renderer that writes them and the kernels that read them;
- ``frame["fov_deg"]``: the horizontal field of view in degrees (the resolution comes from the shape);

together with the poses (N, A, 5) (x, y, z in metres, pitch and yaw in radians) the frame was rendered
from. :func:`check_frame` validates all of that on the host (one cheap numpy pass) so that the kernels
never see NaN or a shape they would index out of; :func:`pixel_ray` and :func:`view_camera` are the
kernels' shared ray set-up; :func:`check_env_idx` checks the env indices that a reset names.
"""

from typing import Any, NamedTuple

import numpy as np
import taichi as ti

from nbvtai.geometry.camera import camera_basis, focal_length_px
from nbvtai.sim.camera import pixel_direction

HIT_SKY = 0
"""``hit_kind`` of a pixel whose ray hit nothing between near and far (its depth is 0)."""
HIT_GROUND = 1
"""``hit_kind`` of a pixel whose ray hit the ground plane z = 0."""
HIT_BUILDING = 2
"""``hit_kind`` of a pixel whose ray hit a triangle of the scene (the building)."""


class CheckedFrame(NamedTuple):
    """A validated frame: contiguous arrays of the dtypes the kernels are compiled for."""

    depth: np.ndarray
    """(N, A, H, W) float32 z-depth in metres, 0 = no hit."""
    hit_kind: np.ndarray
    """(N, A, H, W) uint8 hit kind."""
    poses: np.ndarray
    """(N, A, 5) float32 poses (metres, radians)."""
    fov_deg: float
    """Horizontal field of view in degrees."""
    focal_px: float
    """Focal length in pixels of the W-pixel-wide image."""
    cameras: np.ndarray
    """(N, A, 4, 3) float32 camera origin, forward, right and up (see :func:`camera_frames`)."""


def check_frame(frame: Any, poses: Any, num_envs: int | None) -> CheckedFrame:
    """Validate a frame and its poses; raise a one-line ``ValueError`` naming the bad argument.

    Args:
        frame: the renderer's output dict (see the module docstring).
        poses: (N, A, 5) poses the frame was rendered from (metres, radians).
        num_envs: the batch size N the caller was built for, or None to accept any.
    """
    if not isinstance(frame, dict):
        raise ValueError(f"frame must be the renderer's dict, got {type(frame).__name__}")
    for key in ("depth", "hit_kind", "fov_deg"):
        if key not in frame:
            raise ValueError(f"frame has no {key!r} entry (keys: {', '.join(sorted(map(str, frame)))})")
    depth = np.ascontiguousarray(frame["depth"], dtype=np.float32)
    if depth.ndim != 4:
        raise ValueError(f"frame['depth'] must have shape (N, A, H, W), got {depth.shape}")
    if num_envs is not None and depth.shape[0] != num_envs:
        raise ValueError(f"frame['depth'] holds {depth.shape[0]} envs but this object was built for {num_envs}")
    hit_kind = np.asarray(frame["hit_kind"])
    if hit_kind.shape != depth.shape:
        raise ValueError(f"frame['hit_kind'] has shape {hit_kind.shape}, frame['depth'] has {depth.shape}")
    if hit_kind.dtype != np.uint8:
        if np.any((hit_kind < 0) | (hit_kind > 255)):
            raise ValueError("frame['hit_kind'] holds values outside 0..2")
    hit_kind = np.ascontiguousarray(hit_kind, dtype=np.uint8)
    # One pass each: NaN fails both comparisons, so `~(depth >= 0)` catches NaN and negative depth.
    if not np.all(depth >= 0.0) or not np.all(np.isfinite(depth)):
        bad = np.argwhere(~((depth >= 0.0) & np.isfinite(depth)))[0]
        raise ValueError(
            f"frame['depth'] must be finite and >= 0 (0 = no hit); got {depth[tuple(bad)]} at index {tuple(bad)}"
        )
    if hit_kind.size and int(hit_kind.max()) > HIT_BUILDING:
        raise ValueError(f"frame['hit_kind'] holds {int(hit_kind.max())}; expected 0 sky, 1 ground, 2 building")
    poses = check_frame_poses(poses, depth.shape)
    try:
        fov_deg = float(frame["fov_deg"])
        focal_px = focal_length_px(depth.shape[3], fov_deg)
    except (TypeError, ValueError) as error:
        raise ValueError(f"frame['fov_deg'] is not a usable field of view: {error}") from None
    return CheckedFrame(depth, hit_kind, poses, fov_deg, focal_px, camera_frames(poses))


def check_frame_poses(poses: Any, depth_shape: tuple[int, ...]) -> np.ndarray:
    """(N, A, 5) float32 poses of a frame whose depth is ``depth_shape`` (N, A, H, W); a one-line ``ValueError``
    for another shape or a NaN or infinite value."""
    poses = np.ascontiguousarray(poses, dtype=np.float32)
    if poses.shape != (*depth_shape[:2], 5):
        raise ValueError(
            f"poses must have shape (N, A, 5) = {(*depth_shape[:2], 5)} to match the frame, got {poses.shape}"
        )
    if not np.all(np.isfinite(poses)):
        raise ValueError("poses contain NaN or infinity")
    return poses


def camera_frames(poses: np.ndarray) -> np.ndarray:
    """(N, A, 4, 3) float32 rows origin, forward, right, up of each pose (the kernels' per-camera constants).

    Computed once per camera on the host so that the ray kernels do no trigonometry per pixel.
    """
    forward, right, up = camera_basis(poses)
    return np.ascontiguousarray(np.stack([poses[..., :3], forward, right, up], axis=-2), dtype=np.float32)


@ti.func
def view_camera(cameras: ti.template(), e: ti.i32, a: ti.i32):
    """Origin (metres), forward, right and up (ti.math.vec3 each) of drone (e, a) from :func:`camera_frames`' array.

    Kernels that walk an image row by row read them once per row (see :func:`pixel_ray`).
    """
    origin = ti.math.vec3(cameras[e, a, 0, 0], cameras[e, a, 0, 1], cameras[e, a, 0, 2])
    forward = ti.math.vec3(cameras[e, a, 1, 0], cameras[e, a, 1, 1], cameras[e, a, 1, 2])
    right = ti.math.vec3(cameras[e, a, 2, 0], cameras[e, a, 2, 1], cameras[e, a, 2, 2])
    up = ti.math.vec3(cameras[e, a, 3, 0], cameras[e, a, 3, 1], cameras[e, a, 3, 2])
    return origin, forward, right, up


@ti.func
def pixel_ray(
    cameras: ti.template(), e: ti.i32, a: ti.i32, i: ti.i32, j: ti.i32, width: ti.i32, height: ti.i32, fx: ti.f32
):
    """Origin (metres) and direction (unit component along the optical axis) of pixel (i, j) of drone (e, a).

    ``cameras`` is the (N, A, 4, 3) float32 ndarray of :func:`camera_frames`; ``origin + z_depth * direction``
    is the pixel's hit point. The same as :func:`view_camera` followed by ``pixel_direction``.
    """
    origin, forward, right, up = view_camera(cameras, e, a)
    direction = pixel_direction(forward, right, up, ti.f32(i), ti.f32(j), ti.f32(width), ti.f32(height), fx)
    return origin, direction


def env_mask_array(env_mask: Any, num_envs: int) -> np.ndarray:
    """(N,) uint8 mask of the envs whose views count; all of them when ``env_mask`` is None."""
    if env_mask is None:
        return np.ones(num_envs, np.uint8)
    mask = np.asarray(env_mask)
    if mask.shape != (num_envs,):
        raise ValueError(f"env_mask must have shape ({num_envs},), got {mask.shape}")
    return np.ascontiguousarray(mask.astype(np.uint8))


def check_env_idx(env_idx: Any, num_envs: int | None) -> np.ndarray:
    """(K,) int32 env indices from an int or a 1-D sequence of ints; a one-line ``ValueError`` otherwise.

    Args:
        env_idx: the indices of the envs to act on.
        num_envs: N, the indices must lie in [0, N); None while N is not fixed yet (then only >= 0).
    """
    env_idx = np.atleast_1d(np.asarray(env_idx))
    if env_idx.ndim != 1 or (env_idx.size and not np.issubdtype(env_idx.dtype, np.integer)):
        raise ValueError(f"env_idx must be a 1-D sequence of ints, got {env_idx!r}")
    if env_idx.size and (env_idx.min() < 0 or (num_envs is not None and env_idx.max() >= num_envs)):
        allowed = f"lie in [0, {num_envs})" if num_envs is not None else "be >= 0"
        raise ValueError(f"env_idx must {allowed}, got {env_idx.tolist()}")
    return np.ascontiguousarray(env_idx, dtype=np.int32)
