"""An episode's reconstruction as files (``nbv eval --export DIR``): its fused depth points, trajectory and grid.

Each episode of an evaluation gets a folder ``DIR/<scene>_seed<seed>/`` with

- ``points.ply``: the fused point cloud, every depth point of every view (the building's and the ground's hits;
  a sky pixel has none) back-projected to world coordinates (float32 x, y, z in metres), with three integer
  fields per point: ``view`` (1 to T, as in the trajectory), ``drone`` (1 to A) and ``hit_kind`` (1 ground,
  2 building, as ``nbvtai.sim.frame`` numbers them). A binary PLY written with Open3D's tensor I/O, which reads
  the fields back under the same names and dtypes (``o3d.t.io.read_point_cloud(path).point.view``); the
  reconstruction that Chamfer and the quality scores compare with the ground truth is its building hits,
  de-duplicated on a 1 cm lattice.
- ``trajectory.csv``: one row per view and drone: :data:`TRAJECTORY_COLUMNS`, the pose as the report records it
  and the coverage ratio after the view.
- ``occupancy.npz``: the occupancy grid after the last view, plain arrays (``np.load(path, allow_pickle=False)``
  reads it): ``log_odds`` (X, Y, Z) float32, ``state`` (X, Y, Z) int8 (1 occupied, -1 free, 0 unknown) and
  ``bounds_m`` (2, 3) float64, the grid's min and max corner in metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nbvtai.files import write_atomically, write_npz_atomically, write_text_atomically
from nbvtai.geometry.camera import backproject
from nbvtai.metrics import EpisodeMetrics
from nbvtai.reporting.reports import POSE_FIELDS

POINTS_FILE = "points.ply"
"""The fused point cloud of an episode's folder."""
TRAJECTORY_FILE = "trajectory.csv"
"""The trajectory of an episode's folder."""
OCCUPANCY_FILE = "occupancy.npz"
"""The final occupancy grid of an episode's folder."""
TRAJECTORY_COLUMNS = ("view", "drone", *POSE_FIELDS, "coverage")
"""The trajectory's columns: view and drone (both from 1), the pose (metres, radians), CR after the view."""
POINT_FIELDS = {"view": np.int32, "drone": np.int32, "hit_kind": np.uint8}
"""The per-point fields of ``points.ply`` beside the positions, with their dtypes."""


def episode_folder(root: str | Path, scene: str, seed: int | None) -> Path:
    """The folder of one episode's files under ``root``: ``<scene>_seed<seed>``."""
    return Path(root) / f"{scene}_seed{seed}"


@dataclass
class DepthPoints:
    """The depth points of a batch's episodes, gathered view by view while they run (only when exporting)."""

    episodes: int
    """Episodes of the batch (the envs 0 to episodes - 1; a short batch's padding envs are not kept)."""

    def __post_init__(self) -> None:
        self._parts: list[list[dict[str, np.ndarray]]] = [[] for _ in range(self.episodes)]

    def add(self, frame: dict, view: int, took_view: np.ndarray) -> None:
        """Keep the depth points of ``frame`` (the env's latest, ``BatchedNBVEnv.last_frame``) as view ``view``
        (from 1) of each episode k with ``took_view[k]`` (an env whose episode has ended takes no view)."""
        depth, hit_kind = np.asarray(frame["depth"]), np.asarray(frame["hit_kind"])
        for k in np.flatnonzero(np.asarray(took_view)[: self.episodes]):
            hit = depth[k] > 0.0  # (A, H, W); depth 0 is a ray that hit nothing
            world = backproject(depth[k], np.asarray(frame["poses"])[k], float(frame["fov_deg"]))
            self._parts[k].append({
                "positions": world[hit].astype(np.float32),
                "view": np.full(int(hit.sum()), view, np.int32),
                "drone": (np.nonzero(hit)[0] + 1).astype(np.int32),
                "hit_kind": hit_kind[k][hit].astype(np.uint8),
            })  # fmt: skip

    def cloud(self, k: int) -> dict[str, np.ndarray]:
        """Episode k's points: ``positions`` (M, 3) float32 metres and each of :data:`POINT_FIELDS` (M,)."""
        parts = self._parts[k]
        empty = {"positions": np.zeros((0, 3), np.float32)} | {key: np.zeros(0, t) for key, t in POINT_FIELDS.items()}
        return {key: np.concatenate([p[key] for p in parts]) if parts else value for key, value in empty.items()}


def write_point_cloud(path: Path, cloud: dict[str, np.ndarray]) -> Path:
    """Write :meth:`DepthPoints.cloud`'s points as a binary PLY with Open3D (atomically); return ``path``."""
    import open3d as o3d

    def write(tmp: Path) -> None:
        count = len(cloud["positions"])
        if count == 0:
            # Open3D refuses to write a cloud of no points; the same header with no vertex reads back empty.
            types = {np.int32: "int", np.uint8: "uchar"}
            fields = "".join(f"property {types[t]} {key}\n" for key, t in POINT_FIELDS.items())
            header = "ply\nformat binary_little_endian 1.0\nelement vertex 0\n"
            tmp.write_text(header + "".join(f"property float {a}\n" for a in "xyz") + fields + "end_header\n")
            return
        points = o3d.t.geometry.PointCloud()
        points.point.positions = o3d.core.Tensor(np.ascontiguousarray(cloud["positions"], np.float32))
        for key, dtype in POINT_FIELDS.items():
            setattr(points.point, key, o3d.core.Tensor(np.ascontiguousarray(cloud[key], dtype).reshape(-1, 1)))
        # Open3D picks the format by the suffix, which write_atomically's temporary file keeps.
        if not o3d.t.io.write_point_cloud(str(tmp), points, write_ascii=False):
            raise OSError(f"{path}: Open3D could not write the point cloud")

    return write_atomically(path, write)


def trajectory_csv(episode: EpisodeMetrics) -> str:
    """The text of an episode's ``trajectory.csv`` (:data:`TRAJECTORY_COLUMNS`), from its recorded poses and curve."""
    rows = [list(TRAJECTORY_COLUMNS)]
    for view, (poses, coverage) in enumerate(zip(episode.poses_m_rad, episode.coverage_curve), start=1):
        for drone, pose in enumerate(poses, start=1):
            rows.append([str(view), str(drone), *(repr(float(v)) for v in pose), repr(float(coverage))])
    return "".join(",".join(row) + "\n" for row in rows)


def write_episode(
    root: str | Path,
    episode: EpisodeMetrics,
    cloud: dict[str, np.ndarray],
    log_odds: np.ndarray,
    state: np.ndarray,
    bounds_m: np.ndarray,
) -> Path:
    """Write one episode's folder under ``root`` (the module docstring's three files); return the folder.

    Args:
        root: the export folder (``nbv eval --export DIR``).
        episode: the episode's metrics (its scene, seed, poses and coverage curve).
        cloud: its depth points (:meth:`DepthPoints.cloud`).
        log_odds: (X, Y, Z) float32 log-odds of its occupancy grid after the last view.
        state: (X, Y, Z) int8 voxel states of that grid (1 occupied, -1 free, 0 unknown).
        bounds_m: (2, 3) min and max corner of the grid, metres.
    """
    folder = episode_folder(root, episode.scene, episode.seed)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OSError(f"{folder}: cannot create the episode's export folder ({error.strerror or error})") from error
    write_point_cloud(folder / POINTS_FILE, cloud)
    write_text_atomically(folder / TRAJECTORY_FILE, trajectory_csv(episode))
    grid = {
        "log_odds": np.asarray(log_odds, np.float32),
        "state": np.asarray(state, np.int8),
        "bounds_m": np.asarray(bounds_m, np.float64),
    }
    write_npz_atomically(folder / OCCUPANCY_FILE, grid)
    return folder
