"""What a policy did in one episode of an evaluation report (``nbv show``).

A report (``nbvtai.workflows.evaluate``) records the pose of every view of every episode (``poses_m_rad``). Here the
episode's poses are replayed in an env built with the report's settings: each view is rendered and scored
by the simulator's coverage tracker again, which gives the coverage curve (checked against the report's,
so a dataset changed since the report is refused) and, at the end, which ground-truth points were covered
and which were missed. The picture puts the scene's mesh, the covered and missed ground truth and the
numbered camera frusta of the views beside the episode's coverage curve.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from nbvtai.config import EnvConfig, from_dict, merge
from nbvtai.data import Dataset
from nbvtai.envs.registry import make_env
from nbvtai.geometry.camera import camera_basis, focal_length_px
from nbvtai.geometry.mesh import Mesh
from nbvtai.geometry.placement import IDENTITY, poses_to_scene
from nbvtai.reporting.plotting import save_figure

POSES_KEY = "poses_m_rad"
"""The episode key of the recorded poses (``nbvtai.metrics.EpisodeMetrics.poses_m_rad``)."""
REPLAY_TOLERANCE = 2e-3
"""Largest difference of coverage ratio (a fraction) at any view between the replay and the report. The
same machine replays an episode exactly (the tests hold it to that); a report measured on another arch may
round a few depth pixels into neighbouring voxels (not yet measured on a GPU); a changed mesh or ground truth
changes what every view covers."""
MAX_TRIANGLES = 4000
"""Triangles of the mesh drawn at most (a seeded subset beyond it): mplot3d draws polygons one by one."""
MAX_GT_POINTS = 4000
"""Ground-truth points drawn at most (a seeded subset, covered and missed in their proportion)."""


@dataclass
class EpisodeReplay:
    """One report episode flown again in the simulator."""

    scene: str
    seed: int
    poses: np.ndarray
    """(V, A, 5) float32 poses of the V views (x, y, z metres, pitch, yaw radians) in the mesh's frame: as the
    report holds them, but moved with the building where the episode placed it elsewhere (its ``placement``)."""
    coverage_curve: np.ndarray
    """(V,) float64 coverage ratio after each replayed view."""
    gt_points: np.ndarray
    """(P, 3) float32 ground-truth points of the scene, metres."""
    covered: np.ndarray
    """(P,) bool, the points whose GT voxel the episode's views observed."""
    first_view: np.ndarray
    """(P,) int32 0-based index of the view that first observed each point's GT voxel; -1 for never."""
    mesh: Mesh
    config: EnvConfig
    """The env config of the replay: the report's (its camera gives the frusta)."""


def select_episode(report: dict[str, Any], scene: str, seed: int | None = None) -> dict[str, Any]:
    """The report's episode of ``scene`` under ``seed`` (default: the first seed the report ran).

    Raises:
        ValueError: the scene or the seed is not in the report (the message lists those that are).
    """
    episodes = report["episodes"]
    scenes = sorted({str(e["scene"]) for e in episodes})
    if scene not in scenes:
        raise ValueError(f"scene {scene!r} is not in the report; its scenes: {', '.join(scenes)}")
    of_scene = [e for e in episodes if e["scene"] == scene]
    seeds = [e["seed"] for e in of_scene]
    wanted = seeds[0] if seed is None else seed
    for episode in of_scene:
        if episode["seed"] == wanted:
            return episode
    raise ValueError(f"the report has no episode of {scene} with seed {seed}; its seeds: {', '.join(map(str, seeds))}")


def recorded_poses(episode: dict[str, Any]) -> np.ndarray:
    """(V, A, 5) float32 poses of an episode's views.

    Raises:
        ValueError: the report predates recorded poses (one line that says how to get a report with them).
    """
    poses = episode.get(POSES_KEY)
    if not poses:
        raise ValueError(
            "the report records no poses of its views (written before nbv eval recorded them); "
            "rerun nbv eval with the same arguments for a report nbv show can draw"
        )
    poses = np.asarray(poses, dtype=np.float32)
    if poses.ndim == 2:  # one drone recorded as (V, 5)
        poses = poses[:, None]
    if poses.ndim != 3 or poses.shape[-1] != 5 or poses.shape[0] != len(episode["coverage_curve"]):
        raise ValueError(
            f"the episode's {POSES_KEY} has shape {poses.shape}; it needs one (drones, 5) pose set per view "
            f"of its coverage curve ({len(episode['coverage_curve'])})"
        )
    return poses


def replay_episode(report: dict[str, Any], episode: dict[str, Any], dataset: str | Path | None = None) -> EpisodeReplay:
    """Fly ``episode``'s recorded poses again with the report's env config on its dataset (or ``dataset``).

    Every view is rendered and scored as in the evaluation (the first view included: it is the first pose);
    the curve must match the report's within :data:`REPLAY_TOLERANCE`.

    Raises:
        ValueError: no recorded poses, or the replay's coverage curve differs from the report's (the dataset
            or the code changed since the report was written).
    """
    poses = recorded_poses(episode)
    # The report's settings, on whatever arch this machine has (the tolerance covers the arch's rounding).
    config = merge(from_dict(EnvConfig, report["config"], source="the report's config"), {"arch": "auto"})
    scene = str(episode["scene"])
    data_path = Path(dataset if dataset is not None else report["dataset"])
    env = make_env(data_path, split=report["split"], num_envs=1, num_drones=poses.shape[1], config=config,
                   scenes=[scene])  # fmt: skip
    # The views are taken where the report says they were, without the moves: the poses already are the
    # outcome of the policy's actions and the collision rule.
    env.coverage.reset([0], [0])
    curve = np.zeros(len(poses), np.float64)
    gt_points = env.gt_points(0)
    first_view = np.full(len(gt_points), -1, np.int32)
    # A placed building: the views are flown in the world, the scene is rendered and scored in its own frame.
    placement = np.asarray(episode.get("placement") or IDENTITY, np.float64)
    for view, pose in enumerate(poses):
        local = poses_to_scene(pose[None], placement)
        frame = env.renderer.render(local, env.scene_ids)
        env.coverage.update(frame, local, env.scene_ids)
        curve[view] = env.coverage.ratio()[0]
        # Observed voxels stay observed, so a point's first view is the first after which it reads covered.
        first_view[(first_view < 0) & env.coverage.observed_points(0, gt_points)] = view
    check_replayed_curve(curve, episode, report, env.dataset)
    return EpisodeReplay(
        scene=scene,
        seed=int(episode["seed"]),
        poses=poses_to_scene(poses, placement),
        coverage_curve=curve,
        gt_points=gt_points,
        covered=first_view >= 0,
        first_view=first_view,
        mesh=env.dataset.load_mesh(scene),
        config=config,
    )


def check_replayed_curve(curve: np.ndarray, episode: dict[str, Any], report: dict[str, Any], data: Dataset) -> None:
    """Refuse a replay whose coverage ``curve`` (V,) differs from the episode's by more than :data:`REPLAY_TOLERANCE`.

    Raises:
        ValueError: naming the view that differs most, both values, and whether the dataset's content hash
            differs from the report's (else the code changed).
    """
    reported = np.asarray(episode["coverage_curve"], np.float64)
    curve = np.asarray(curve, np.float64)
    worst = int(np.argmax(np.abs(curve - reported)))
    if abs(curve[worst] - reported[worst]) <= REPLAY_TOLERANCE:
        return
    changed = ""
    if report["dataset_content_sha256"] != data.content_sha256():
        changed = "; the dataset's content hash differs from the report's too"
    raise ValueError(
        f"replaying {episode['scene']} (seed {episode['seed']}) gives coverage {curve[worst]:.4f} at view "
        f"{worst + 1}, the report {reported[worst]:.4f}: {data.path} or the code changed since the report{changed}; "
        "rerun nbv eval on the dataset as it is"
    )


def frustum_corners(poses: np.ndarray, width_px: int, height_px: int, fov_deg: float, depth_m: float) -> np.ndarray:
    """(..., 4, 3) corners, metres, of the image rectangle at z-depth ``depth_m`` of cameras at ``poses`` (..., 5).

    The corners follow docs/design.md's camera model (pinhole, horizontal field of view ``fov_deg``):
    top left, top right, bottom right, bottom left as seen by the camera.
    """
    forward, right, up = camera_basis(poses)
    fx = focal_length_px(width_px, fov_deg)
    half_w, half_h = (width_px / 2.0) / fx, (height_px / 2.0) / fx
    signs = np.array([[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]])  # (right, up) of each corner
    directions = (
        forward[..., None, :]
        + signs[:, 0, None] * half_w * right[..., None, :]
        + signs[:, 1, None] * half_h * up[..., None, :]
    )
    return np.asarray(poses, np.float64)[..., None, :3] + depth_m * directions


def plot_episode(report: dict[str, Any], episode: dict[str, Any], replay: EpisodeReplay, out: str | Path) -> Path:
    """The picture of a replayed episode: left the scene in 3-D (mesh, covered and missed ground truth, the
    numbered camera frusta and the path between them), right the coverage curve. Written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    rng = np.random.default_rng(0)
    figure = plt.figure(figsize=(14.0, 6.4))
    grid = figure.add_gridspec(1, 2, width_ratios=[2.1, 1.0])
    # Drawn in the order added (mesh, covered, missed, frusta): the missed points must not hide behind the rest.
    scene_axis = figure.add_subplot(grid[0, 0], projection="3d", computed_zorder=False)
    curve_axis = figure.add_subplot(grid[0, 1])

    triangles = replay.mesh.triangle_vertices()
    if len(triangles) > MAX_TRIANGLES:
        triangles = triangles[rng.choice(len(triangles), MAX_TRIANGLES, replace=False)]
    scene_axis.add_collection3d(
        Poly3DCollection(triangles, facecolor=(0.55, 0.55, 0.55, 0.18), edgecolor=(0.4, 0.4, 0.4, 0.1), linewidth=0.2)
    )
    shown = np.arange(len(replay.gt_points))
    if shown.size > MAX_GT_POINTS:
        shown = np.sort(rng.choice(shown, MAX_GT_POINTS, replace=False))
    share = replay.covered.mean()
    # The missed points are the ones to find: larger and opaque, the covered ones faint.
    for mask, size, colour, alpha, label in (
        (replay.covered[shown], 1.0, "tab:blue", 0.35, f"covered ground truth ({100 * share:.1f}% of the points)"),
        (~replay.covered[shown], 5.0, "tab:red", 1.0, f"missed ({100 * (1 - share):.1f}%)"),
    ):
        points = replay.gt_points[shown[mask]]
        scene_axis.scatter(*points.T, s=size, c=colour, alpha=alpha, depthshade=False, label=label)

    camera = replay.config.camera
    views, drones = replay.poses.shape[:2]
    extent = float(np.ptp(replay.mesh.bounds(), axis=0).max())
    corners = frustum_corners(replay.poses, camera.depth_width, camera.depth_height, camera.fov_deg, 0.08 * extent)
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.9, views))
    positions = replay.poses[..., :3].astype(np.float64)
    for d in range(drones):
        scene_axis.plot(*positions[:, d].T, color="0.25", linewidth=0.8, linestyle="--")
        for v in range(views):
            apex, rim = positions[v, d], corners[v, d]
            edges = [[apex, c] for c in rim] + [[rim[k], rim[(k + 1) % 4]] for k in range(4)]
            scene_axis.add_collection3d(Line3DCollection(edges, colors=[colours[v]], linewidths=0.9))
            scene_axis.text(*(apex + [0.0, 0.0, 0.03 * extent]), str(v + 1), fontsize=7, color="black")
    everything = np.concatenate([replay.mesh.bounds(), positions.reshape(-1, 3), corners.reshape(-1, 3)])
    low, high = everything.min(axis=0), everything.max(axis=0)
    scene_axis.set_xlim(low[0], high[0])
    scene_axis.set_ylim(low[1], high[1])
    scene_axis.set_zlim(0.0, high[2])
    # Metres alike on all axes; zoomed, as mplot3d leaves a wide margin around the box.
    scene_axis.set_box_aspect(np.maximum(high - np.array([low[0], low[1], 0.0]), 1e-3), zoom=1.25)
    scene_axis.set_xlabel("x (m)")
    scene_axis.set_ylabel("y (m)")
    scene_axis.set_zlabel("z (m)")
    scene_axis.view_init(elev=28, azim=-60)
    legend = scene_axis.legend(loc="upper left", fontsize=8, markerscale=4)
    for handle in legend.legend_handles:
        handle.set_alpha(1.0)
    scene_axis.set_title(f"{views} views, numbered and coloured in order (dashed: the path)", fontsize=9)

    total = int(report["views"])
    curve = 100 * replay.coverage_curve
    number = np.arange(1, len(curve) + 1)
    curve_axis.plot(number, curve, color="0.3", linewidth=1.2, zorder=1)
    curve_axis.scatter(number, curve, c=colours, s=22, zorder=2)
    if len(curve) < total:  # the episode ended early; the metrics keep its last value
        curve_axis.plot([len(curve), total], [curve[-1], curve[-1]], color="0.3", linestyle=":", linewidth=1.0)
    curve_axis.set_xlim(1, max(total, 2))
    curve_axis.set_ylim(0, 100)
    curve_axis.set_xlabel("view")
    curve_axis.set_ylabel("coverage ratio (%)")
    curve_axis.grid(True, alpha=0.3)
    curve_axis.set_title(
        f"coverage (depth {camera.depth_width}x{camera.depth_height}, voxel {replay.config.coverage.voxel_size_m} m)",
        fontsize=9,
    )
    seeds = f", seed {replay.seed}" if len(report.get("seeds", [])) > 1 else ""
    figure.suptitle(
        f"{report['policy']} on {replay.scene}{seeds}: AUC {100 * episode['auc']:.1f}%, "
        f"final coverage {100 * episode['final_coverage']:.1f}%"
    )
    return save_figure(figure, out, dpi=110)


def show_episode(
    report: dict[str, Any], scene: str, out: str | Path, seed: int | None = None, dataset: str | Path | None = None
) -> tuple[Path, EpisodeReplay]:
    """``nbv show``: pick the episode, replay it, draw it into ``out``; return the picture's path and the replay."""
    episode = select_episode(report, scene, seed)
    recorded_poses(episode)  # an old report is refused before an env is built
    replay = replay_episode(report, episode, dataset)
    return plot_episode(report, episode, replay, out), replay
