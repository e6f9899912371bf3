"""Replayed episodes in 3-D as one self-contained HTML page (``nbv show --html``).

The page holds everything it shows: three.js (vendored from its npm package under ``viewer/``, with its
licence) and the page's module are inlined as ``data:`` modules of an import map, the episodes as JSON in a
``<script type="application/json">`` element, and a Content-Security-Policy that allows no network address,
so the file opens offline and sends nothing. It shows the scene's mesh decimated to :data:`TRIANGLE_BUDGET`,
the ground-truth points coloured by the view that first covered them (grey: not covered), the camera frusta
and the path between them, and a slider over the views; several reports of one scene stand side by side
under one shared camera. ``#view=T`` in the address opens the page at view T.

The episodes come from :func:`nbvtai.reporting.show.replay_episode`, which checks the replay against the
report: the colours are the simulator's coverage, view by view. :func:`show_export_html` makes the same page of
one episode's folder of ``nbv eval --export`` (its building hits by view, its trajectory and coverage; no mesh).
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from nbvtai.files import write_text_atomically
from nbvtai.geometry.mesh import Mesh
from nbvtai.reporting.show import EpisodeReplay, frustum_corners, recorded_poses, replay_episode, select_episode

ASSETS = Path(__file__).with_name("viewer")
"""The page's vendored JavaScript: three.js's ES module build and OrbitControls (npm ``three``, MIT, its
LICENSE beside them) and the viewer's own module."""
THREE_REVISION = "170"
"""three.js's revision vendored in :data:`ASSETS` (npm ``three@0.170.0``, the last with a one-file module)."""
TRIANGLE_BUDGET = 20_000
"""Triangles of the mesh on the page at most (Open3D's quadric decimation beyond it): about 0.5 MB of JSON."""
GT_POINT_BUDGET = 100_000
"""Ground-truth points on the page at most (a seeded subset beyond it): a scene of ``nbv preprocess``'s
default 100,000 points is shown whole, about 2 MB of JSON."""
SIZE_BUDGET_BYTES = 5_000_000
"""What a page of one house stays under: 3.1 MB for a procedural house of 100,000 GT points at 30 views
(three.js 0.95 MB, the points 2.2 MB), about 0.2 MB more for each further report."""
FRUSTUM_DEPTH_SHARE = 0.08
"""Depth of a drawn frustum as a share of the mesh's largest extent."""
SETTINGS_SHOWN = ("dataset", "split", "views", "gt", "depth_resolution", "coverage_voxel_m", "checkpoint")
"""The report's settings written under each panel, where the report has them."""
BACKGROUND_COLOUR = "#ffffff"
NOT_COVERED_COLOUR = "#b0b0b0"
"""Grey of a ground-truth point not covered (yet, at the slider's view)."""
POSITION_DECIMALS = 3
"""Metres are written to 1 mm. A GT point keeps its coverage cell: the lattice's faces lie 2.5 mm off round
coordinates (:data:`nbvtai.geometry.cells.DEFAULT_COVERAGE_ORIGIN_M`), half a millimetre off any rounded value."""


def decimated_mesh(mesh: Mesh, budget: int = TRIANGLE_BUDGET) -> tuple[np.ndarray, np.ndarray]:
    """``mesh``'s (V, 3) float64 vertices (metres) and (T, 3) int64 triangles, at most ``budget`` triangles.

    A mesh within the budget is kept as it is; a larger one is simplified by quadric error decimation
    (Garland & Heckbert 1997, Open3D's ``simplify_quadric_decimation``), which keeps the walls' planes.
    """
    if mesh.num_triangles <= budget:
        return mesh.vertices.astype(np.float64), mesh.triangles.astype(np.int64)
    simplified = mesh.to_open3d().simplify_quadric_decimation(target_number_of_triangles=int(budget))
    simplified.remove_unreferenced_vertices()
    return np.asarray(simplified.vertices, np.float64), np.asarray(simplified.triangles, np.int64)


def _rounded(array: np.ndarray) -> list[float]:
    return np.round(np.asarray(array, np.float64), POSITION_DECIMALS).ravel().tolist()


def view_colours(views: int) -> list[str]:
    """One ``#rrggbb`` colour per view, in order: matplotlib's viridis over [0, 0.9], as ``nbv show``'s PNG."""
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    return [to_hex(c) for c in colormaps["viridis"](np.linspace(0.0, 0.9, views))]


def viewer_data(
    episodes: Sequence[tuple[dict[str, Any], dict[str, Any], EpisodeReplay]], triangle_budget: int = TRIANGLE_BUDGET
) -> dict[str, Any]:
    """The page's JSON of ``episodes`` ((report, episode, replay) of one scene, one panel each).

    ``gt_points`` is flat (x, y, z metres per point); each panel's ``first_view`` holds, per point, the 0-based
    view that first covered it (-1: never), ``positions`` the (views, drones, 3) camera centres and
    ``frusta`` the (views, drones, 4, 3) corners of :func:`nbvtai.reporting.show.frustum_corners`, flat.

    Raises:
        ValueError: no episode, or the episodes' scenes, drones or ground truth differ (one scene per page).
    """
    if not episodes:
        raise ValueError("the viewer needs at least one episode")
    first = episodes[0][2]
    for report, _, replay in episodes[1:]:
        if replay.scene != first.scene:
            raise ValueError(f"{report['policy']}'s episode is of {replay.scene}, the first of {first.scene}")
        if replay.poses.shape[1] != first.poses.shape[1]:
            raise ValueError(f"{report['policy']} flew {replay.poses.shape[1]} drones, the first {len(first.poses[0])}")
        if not np.array_equal(replay.gt_points, first.gt_points):
            raise ValueError(
                f"{report['policy']}'s dataset holds other ground truth of {first.scene} than the first report's"
            )
    shown = np.arange(len(first.gt_points))
    if shown.size > GT_POINT_BUDGET:
        shown = np.sort(np.random.default_rng(0).choice(shown, GT_POINT_BUDGET, replace=False))
    vertices, triangles = decimated_mesh(first.mesh, triangle_budget)
    extent = float(np.ptp(first.mesh.bounds(), axis=0).max())
    panels = []
    for report, episode, replay in episodes:
        camera = replay.config.camera
        corners = frustum_corners(
            replay.poses, camera.depth_width, camera.depth_height, camera.fov_deg, FRUSTUM_DEPTH_SHARE * extent
        )
        settings = {key: report[key] for key in SETTINGS_SHOWN if report.get(key) is not None}
        commit = (report.get("provenance") or {}).get("commit")
        if commit:
            settings["commit"] = str(commit)[:12]
        panels.append(
            {
                "policy": str(report["policy"]),
                "seed": replay.seed,
                "auc": float(episode["auc"]),
                "final_coverage": float(episode["final_coverage"]),
                "settings": settings,
                "views": len(replay.poses),
                "coverage_curve": np.round(replay.coverage_curve, 6).tolist(),
                "positions": _rounded(replay.poses[..., :3]),
                "frusta": _rounded(corners),
                "first_view": replay.first_view[shown].astype(int).tolist(),
            }
        )
    views = max(panel["views"] for panel in panels)
    return {
        "scene": first.scene,
        "drones": int(first.poses.shape[1]),
        "views": views,
        "view_colours": view_colours(views),
        "not_covered_colour": NOT_COVERED_COLOUR,
        "background_colour": BACKGROUND_COLOUR,
        "gt_points": _rounded(first.gt_points[shown]),
        "gt_points_in_scene": len(first.gt_points),
        "mesh": {
            "vertices": _rounded(vertices),
            "triangles": triangles.ravel().tolist(),
            "triangles_in_scene": first.mesh.num_triangles,
        },
        "panels": panels,
    }


def _module_url(name: str) -> str:
    """A ``data:`` URL of the vendored module ``name``: an import map may name it, and nothing is fetched."""
    return "data:text/javascript;base64," + base64.b64encode((ASSETS / name).read_bytes()).decode("ascii")


def _inline_json(data: Any) -> str:
    # "</" would close the <script> element early; "<\/" reads back as the same JSON string.
    return json.dumps(data, separators=(",", ":")).replace("</", "<\\/")


PAGE = """<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta http-equiv="Content-Security-Policy"
      content="default-src 'none'; script-src 'unsafe-inline' data:; style-src 'unsafe-inline'; img-src data:">
<title>{title}</title>
<style>
  body {{ margin: 0; font: 13px system-ui, sans-serif; color: #202020; background: {background}; }}
  header {{ display: flex; gap: 1.5em; align-items: center; padding: 8px 12px; border-bottom: 1px solid #ddd; }}
  header input {{ flex: 1; max-width: 40em; }}
  #stage {{ position: relative; height: calc(100vh - 44px); }}
  #scene {{ width: 100%; height: 100%; display: block; }}
  #overlays {{ position: absolute; inset: 0; display: flex; pointer-events: none; }}
  .panel {{ flex: 1; padding: 8px 12px; border-left: 1px solid #eee; }}
  .policy {{ font-weight: 600; font-size: 15px; }}
  .settings {{ color: #606060; font-size: 11px; max-width: 60em; }}
  .coverage {{ margin-top: 4px; font-size: 14px; }}
  #errors {{ color: #b00020; margin: 0 12px; white-space: pre-wrap; }}
  .legend span {{ display: inline-block; width: 10px; height: 10px; margin: 0 3px 0 8px; }}
</style>
<script>
  // Any error shows on the page (and the tests read it from the DOM).
  const reportError = (text) => {{ document.getElementById("errors").textContent += text + "\\n"; }};
  window.addEventListener("error", (event) => reportError(String(event.message)));
  window.addEventListener("unhandledrejection", (event) => reportError(String(event.reason)));
  document.addEventListener("securitypolicyviolation", (event) => reportError("blocked " + event.blockedURI));
  const consoleError = console.error.bind(console);
  console.error = (...parts) => {{ reportError(parts.join(" ")); consoleError(...parts); }};
</script>
<script type="importmap">{import_map}</script>
</head>
<body>
<header>
  <label for="view">view</label>
  <input id="view" type="range" min="1" max="1" step="1" value="1">
  <span id="view-text"></span>
  <span class="legend">{legend}</span>
  <span>{points}</span>
</header>
<pre id="errors"></pre>
<div id="stage"><canvas id="scene"></canvas><div id="overlays"></div></div>
<script type="application/json" id="episode-data">{data}</script>
<script type="module">import "nbvtai-viewer";</script>
</body>
</html>
"""
"""The page; its fields are filled by :func:`viewer_html` (the JSON and the import map escaped for a script)."""


def _page(data: dict[str, Any], title: str, points: str, legend: str) -> str:
    """The page of ``data`` (:func:`viewer_data`'s layout) under ``title``, with ``points`` (text) in its header
    and ``legend`` (HTML) after the colour ramp of its views."""
    import_map = {
        "imports": {
            "three": _module_url("three.module.min.js"),
            "three/addons/controls/OrbitControls.js": _module_url("OrbitControls.js"),
            "nbvtai-viewer": _module_url("viewer.js"),
        }
    }
    ramp = (
        f'<span style="background: linear-gradient(90deg, {data["view_colours"][0]}, {data["view_colours"][-1]});\n'
        f'    width: 60px"></span>'
    )
    return PAGE.format(
        title=html.escape(title),
        background=BACKGROUND_COLOUR,
        import_map=_inline_json(import_map),
        legend=ramp + legend,
        points=html.escape(points),
        data=_inline_json(data),
    )


def viewer_html(episodes: Sequence[tuple[dict[str, Any], dict[str, Any], EpisodeReplay]]) -> str:
    """The self-contained page of ``episodes`` ((report, episode, replay) of one scene, side by side)."""
    data = viewer_data(episodes)
    policies = ", ".join(panel["policy"] for panel in data["panels"])
    points = f"{len(data['gt_points']) // 3:,} of {data['gt_points_in_scene']:,} ground-truth points"
    legend = (
        f'first covered at view 1 &hellip; {data["views"]}<span style="background: {NOT_COVERED_COLOUR}"></span>not\n'
        "    covered"
    )
    return _page(data, f"{policies} on {data['scene']}", points, legend)


def show_episodes_html(
    reports: Sequence[dict[str, Any]],
    scene: str,
    out: str | Path,
    seed: int | None = None,
    dataset: str | Path | None = None,
) -> tuple[Path, list[EpisodeReplay]]:
    """``nbv show --html``: replay each report's episode of ``scene`` (under ``seed``, default each report's
    first) on its dataset (or ``dataset``) and write the page to ``out`` atomically; return it and the replays.

    Raises:
        ValueError: as :func:`nbvtai.reporting.show.replay_episode` and :func:`viewer_data`.
    """
    episodes = [select_episode(report, scene, seed) for report in reports]
    for episode in episodes:
        recorded_poses(episode)  # an old report is refused before an env is built
    replays = [replay_episode(report, episode, dataset) for report, episode in zip(reports, episodes)]
    page = viewer_html(list(zip(reports, episodes, replays)))
    return write_text_atomically(out, page), replays


def _exported_poses(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The (views, drones, 5) poses (metres, radians) and (views,) coverage ratios of a ``trajectory.csv``.

    Raises:
        ValueError: the file's columns or rows are not :data:`nbvtai.reporting.export.TRAJECTORY_COLUMNS`'
            views 1..T, each with drones 1..A.
    """
    import csv

    from nbvtai.reporting.export import TRAJECTORY_COLUMNS

    rows = list(csv.reader(path.read_text(encoding="utf-8").splitlines()))
    if not rows or tuple(rows[0]) != TRAJECTORY_COLUMNS:
        raise ValueError(f"{path}: expected the columns {','.join(TRAJECTORY_COLUMNS)}")
    try:
        table = np.array([[float(value) for value in row] for row in rows[1:]], np.float64).reshape(-1, 8)
    except ValueError as error:
        raise ValueError(f"{path}: a row is not {len(TRAJECTORY_COLUMNS)} numbers ({error})") from None
    drones = int(table[:, 1].max()) if len(table) else 0
    views = len(table) // max(drones, 1)
    expected = np.stack(np.meshgrid(np.arange(1, views + 1), np.arange(1, drones + 1), indexing="ij"), -1)
    if not len(table) or len(table) != views * drones or not np.array_equal(table[:, :2], expected.reshape(-1, 2)):
        raise ValueError(f"{path}: expected one row per view 1..T and drone 1..A, in that order")
    coverage = table[:, 7].reshape(views, drones)
    return table[:, 2:7].reshape(views, drones, 5), coverage[:, 0]


def export_viewer_data(folder: str | Path, point_budget: int = GT_POINT_BUDGET) -> dict[str, Any]:
    """The page's JSON (:func:`viewer_data`'s layout) of one episode's folder of ``nbv eval --export``.

    Its points are the fused cloud's building hits (a seeded subset of ``point_budget`` beyond it), ordered by
    view; ``first_view`` holds the 0-based view that saw each and ``points_through_view`` how many of them the
    views 1..t saw, so that the slider shows those. The frusta and path come from ``trajectory.csv`` (drawn with
    :class:`nbvtai.config.CameraConfig`'s default image shape and field of view: the folder records no camera),
    the coverage from its ``coverage`` column. The folder holds no mesh: the page shows none.

    Raises:
        ValueError: the folder is not named ``<scene>_seed<seed>``, or a file is missing or malformed.
    """
    from nbvtai.config import CameraConfig
    from nbvtai.metrics import coverage_auc
    from nbvtai.reporting.export import POINTS_FILE, TRAJECTORY_FILE
    from nbvtai.sim.frame import HIT_BUILDING

    folder = Path(folder)
    scene, _, seed = folder.name.rpartition("_seed")
    if not scene or not seed.isdigit():
        raise ValueError(f"{folder}: not an episode's export folder (<scene>_seed<seed>, as nbv eval --export writes)")
    for name in (POINTS_FILE, TRAJECTORY_FILE):
        if not (folder / name).is_file():
            raise ValueError(f"{folder}: no {name} (an episode's folder of nbv eval --export holds one)")
    poses, coverage = _exported_poses(folder / TRAJECTORY_FILE)
    views = len(poses)
    cloud = _read_exported_points(folder / POINTS_FILE)
    if cloud["view"].size and (cloud["view"].min() < 1 or cloud["view"].max() > views):
        raise ValueError(f"{folder / POINTS_FILE}: a point's view is outside the trajectory's views 1..{views}")
    building = np.flatnonzero(cloud["hit_kind"] == HIT_BUILDING)
    shown = building
    if shown.size > point_budget:
        shown = np.sort(np.random.default_rng(0).choice(building, point_budget, replace=False))
    shown = shown[np.argsort(cloud["view"][shown], kind="stable")]
    points, first_view = cloud["positions"][shown].astype(np.float64), cloud["view"][shown] - 1
    extent_of = points if len(points) else poses[..., :3].reshape(-1, 3)
    extent = max(float(np.ptp(extent_of, axis=0).max()), 1.0)  # one view and no hit: frusta still drawn
    camera = CameraConfig()
    depth = FRUSTUM_DEPTH_SHARE * extent
    corners = frustum_corners(poses, camera.depth_width, camera.depth_height, camera.fov_deg, depth)
    panel = {
        "policy": f"{folder.parent.name}/{folder.name}",
        "seed": int(seed),
        "auc": coverage_auc(coverage, views),
        "final_coverage": float(coverage[-1]),
        "settings": {"views": views, "depth points": int(len(cloud["view"])), "building hits": int(building.size)},
        "views": views,
        "coverage_curve": np.round(coverage, 6).tolist(),
        "positions": _rounded(poses[..., :3]),
        "frusta": _rounded(corners),
        "first_view": first_view.astype(int).tolist(),
        "points_through_view": np.searchsorted(first_view, np.arange(views), side="right").astype(int).tolist(),
    }
    return {
        "scene": scene,
        "drones": int(poses.shape[1]),
        "views": views,
        "view_colours": view_colours(views),
        "not_covered_colour": NOT_COVERED_COLOUR,
        "background_colour": BACKGROUND_COLOUR,
        "gt_points": _rounded(points),
        "gt_points_in_scene": int(building.size),
        "mesh": {"vertices": [], "triangles": [], "triangles_in_scene": 0},
        "panels": [panel],
    }


def _read_exported_points(path: Path) -> dict[str, np.ndarray]:
    """``points.ply``'s (M, 3) ``positions`` (metres) and its (M,) ``view`` and ``hit_kind`` fields."""
    import open3d as o3d

    cloud = o3d.t.io.read_point_cloud(str(path))
    if "positions" not in cloud.point:  # Open3D reads a header of no vertex as an empty cloud
        return {"positions": np.zeros((0, 3)), "view": np.zeros(0, np.int64), "hit_kind": np.zeros(0, np.int64)}
    missing = [key for key in ("view", "hit_kind") if key not in cloud.point]
    if missing:
        raise ValueError(f"{path}: no {' or '.join(missing)} field per point (nbv eval --export writes both)")
    return {
        "positions": cloud.point.positions.numpy(),
        "view": cloud.point["view"].numpy().ravel().astype(np.int64),
        "hit_kind": cloud.point["hit_kind"].numpy().ravel().astype(np.int64),
    }


def show_export_html(folder: str | Path, out: str | Path) -> tuple[Path, dict[str, Any]]:
    """``nbv show --export FOLDER --html OUT``: write the page of one episode's export folder to ``out``
    atomically; return it and the page's data (:func:`export_viewer_data`, whose errors it raises)."""
    data = export_viewer_data(folder)
    points = f"{len(data['gt_points']) // 3:,} of {data['gt_points_in_scene']:,} building hits"
    title = f"{data['panels'][0]['policy']}: {data['scene']}"
    page = _page(data, title, points, f"seen at view 1 &hellip; {data['views']}")
    return write_text_atomically(out, page), data
