"""nbv show --html: the self-contained 3-D page of replayed episodes, its data, and the page in a real browser."""

import csv
import io
import json
import re
import shutil
import subprocess
from html.parser import HTMLParser

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from nbvtai.data import Dataset
from nbvtai.geometry.cells import DEFAULT_COVERAGE_ORIGIN_M, voxel_cells
from nbvtai.reporting.export import POINTS_FILE, TRAJECTORY_FILE, episode_folder
from nbvtai.reporting.reports import read_report, write_report
from nbvtai.reporting.viewer import (
    ASSETS,
    BACKGROUND_COLOUR,
    GT_POINT_BUDGET,
    SIZE_BUDGET_BYTES,
    THREE_REVISION,
    TRIANGLE_BUDGET,
    decimated_mesh,
    export_viewer_data,
)

runner = CliRunner()
VIEWS = 6
CHROMIUM = shutil.which("chromium")
CHROMIUM_FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    # WebGL without a GPU: SwiftShader, which headless chromium no longer picks by itself.
    "--enable-unsafe-swiftshader", "--virtual-time-budget=10000", "--window-size=1200,800",
]  # fmt: skip


class _Page(HTMLParser):
    """The elements of a page that load something (their src and href) and its JSON data element."""

    def __init__(self):
        super().__init__()
        self.sources: list[str] = []
        self.data_text = ""
        self._in_data = False

    def handle_starttag(self, tag, attrs):
        attributes = dict(attrs)
        self.sources += [attributes[key] for key in ("src", "href") if attributes.get(key)]
        self._in_data = tag == "script" and attributes.get("type") == "application/json"

    def handle_data(self, data):
        if self._in_data:
            self.data_text += data

    def handle_endtag(self, tag):
        self._in_data = False


@pytest.fixture(scope="module")
def reports(uniform_report_of, tmp_path_factory):
    """Two reports of the tiny test split: uniform-hemisphere's and the same episodes under another name."""
    first = uniform_report_of(VIEWS)
    copy = read_report(first)
    copy["policy"] = "uniform-again"
    second, _ = write_report(copy, tmp_path_factory.mktemp("again") / "again.json")
    return first, second


@pytest.fixture(scope="module")
def page(reports, tmp_path_factory):
    """(path, the report read back, its scene) of nbv show --html on both reports, side by side."""
    report = read_report(reports[0])
    scene = report["episodes"][0]["scene"]
    out = tmp_path_factory.mktemp("viewer") / "episode.html"
    result = runner.invoke(app, ["show", str(reports[0]), str(reports[1]), "--scene", scene, "--html", str(out)])
    assert result.exit_code == 0, result.output
    assert f"wrote {out}" in result.output.replace("\n", "")
    return out, report, scene


def _data(path):
    parser = _Page()
    parser.feed(path.read_text(encoding="utf-8"))
    return parser, json.loads(parser.data_text)


def test_page_is_one_file_under_its_budget_that_names_no_network_address(page):
    path, _, _ = page
    text = path.read_text(encoding="utf-8")
    assert path.stat().st_size < SIZE_BUDGET_BYTES
    parser, _ = _data(path)
    assert parser.sources == []  # every script is inline; nothing is linked
    assert "http://" not in text and "https://" not in text
    assert "default-src 'none'" in text  # the browser refuses any request the page might try
    # three.js's own revision constant is the one the module names.
    assert (ASSETS / "three.module.min.js").read_text()[:200].find(f'const t="{THREE_REVISION}"') > 0
    assert (ASSETS / "LICENSE").read_text().startswith("The MIT License")


def test_points_are_coloured_by_the_view_that_first_covered_them(page):
    path, report, scene = page
    _, data = _data(path)
    (episode,) = [e for e in report["episodes"] if e["scene"] == scene and e["seed"] == report["seeds"][0]]
    points = np.asarray(data["gt_points"]).reshape(-1, 3)
    assert data["scene"] == scene and [p["policy"] for p in data["panels"]] == [report["policy"], "uniform-again"]
    assert len(points) == data["gt_points_in_scene"] == len(Dataset(report["dataset"]).gt_points(scene))
    assert len(data["view_colours"]) == VIEWS
    # The replay's coverage rule: a GT voxel counts once, covered by any point in it.
    cells = voxel_cells(points, np.full(3, DEFAULT_COVERAGE_ORIGIN_M), report["coverage_voxel_m"])
    total = len(np.unique(cells, axis=0))
    for panel in data["panels"]:
        first_view = np.asarray(panel["first_view"])
        assert first_view.shape == (len(points),) and first_view.min() >= -1 and first_view.max() < VIEWS
        for view in range(VIEWS):
            covered = len(np.unique(cells[(first_view >= 0) & (first_view <= view)], axis=0))
            assert covered / total == pytest.approx(episode["coverage_curve"][view], abs=1e-12)
        assert (first_view == -1).any()  # the tiny episode leaves some ground truth unseen: shown grey
        np.testing.assert_allclose(
            np.asarray(panel["positions"]).reshape(VIEWS, 1, 3), np.asarray(episode["poses_m_rad"])[..., :3], atol=5e-4
        )


def test_mesh_is_decimated_to_the_budget(nbv_dataset, page):
    _, report, scene = page
    mesh = Dataset(nbv_dataset).load_mesh(scene)
    assert mesh.num_triangles <= TRIANGLE_BUDGET  # the tiny house is on the page whole
    _, data = _data(page[0])
    assert len(data["mesh"]["triangles"]) == 3 * mesh.num_triangles
    budget = mesh.num_triangles // 4
    vertices, triangles = decimated_mesh(mesh, budget)
    assert 0 < len(triangles) <= budget
    assert triangles.min() >= 0 and triangles.max() < len(vertices)
    # Quadric decimation keeps the building's box (its corners are where the error is largest to move).
    box = mesh.bounds().astype(np.float64)
    np.testing.assert_allclose([vertices.min(axis=0), vertices.max(axis=0)], box, atol=0.05 * np.ptp(box))


def test_several_reports_need_html(reports, tmp_path):
    args = ["show", str(reports[0]), str(reports[1]), "--scene", "x", "--out", str(tmp_path / "p.png")]
    result = runner.invoke(app, args)
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "--out draws one report, got 2" in lines[0] and "--html" in lines[0]


def _chromium(args, tmp_path):
    command = [CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'profile'}", *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=120)


def _non_background(image):
    background = np.array([int(BACKGROUND_COLOUR[i : i + 2], 16) / 255 for i in (1, 3, 5)])
    return np.abs(image[..., :3] - background).max(axis=-1) > 0.05


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium on this machine (.ci/run installs Debian's chromium)")
def test_page_draws_in_a_headless_browser_and_the_slider_changes_it(page, tmp_path):
    from matplotlib.image import imread

    path, report, scene = page
    (episode,) = [e for e in report["episodes"] if e["scene"] == scene and e["seed"] == report["seeds"][0]]
    coverage_texts, pictures = {}, {}
    for view in (1, VIEWS):
        url = f"{path.as_uri()}#view={view}"
        dom = _chromium(["--dump-dom", url], tmp_path)
        assert dom.returncode == 0, dom.stderr[-2000:]
        errors = re.search(r'<pre id="errors">(.*?)</pre>', dom.stdout, re.S)
        assert errors is not None and errors.group(1) == "", errors and errors.group(1)[:2000]
        assert 'data-ready="true"' in dom.stdout and f'data-view="{view}"' in dom.stdout
        coverage_texts[view] = re.findall(r'class="coverage">([^<]*)<', dom.stdout)
        expected = f"after view {view}: coverage ratio {100 * episode['coverage_curve'][view - 1]:.1f}%"
        assert coverage_texts[view] == [expected, expected]  # both panels
        shot = tmp_path / f"view{view}.png"
        result = _chromium([f"--screenshot={shot}", url], tmp_path)
        assert result.returncode == 0 and shot.exists(), result.stderr[-2000:]
        assert "Uncaught" not in result.stderr
        pictures[view] = imread(shot)[..., :3]
    assert coverage_texts[1] != coverage_texts[VIEWS]
    first, last = pictures[1], pictures[VIEWS]
    height, width = last.shape[:2]
    drawn = _non_background(last[height // 4 :])  # below the header and the panels' text
    # Both panels draw the scene: each half of the canvas has the mesh, the points and the frusta.
    assert drawn[:, : width // 2].mean() > 0.01 and drawn[:, width // 2 :].mean() > 0.01
    # Another view recolours the points and draws more frusta.
    assert (np.abs(first - last).max(axis=-1) > 0.05).sum() > 200


@pytest.fixture(scope="module")
def export_page(nbv_dataset, small_config, tmp_path_factory):
    """(page, episode folder) of nbv show --export on the random planner's exported episode of the tiny test split."""
    from nbvtai.policies.registry import make_planner
    from nbvtai.workflows.evaluate import evaluation_env, run_episodes

    data, planner = Dataset(nbv_dataset), make_planner("random")
    scenes = data.scenes("test")
    env = evaluation_env(planner, data, "test", VIEWS, small_config, 2, len(scenes))
    root = tmp_path_factory.mktemp("export")
    episodes, _ = run_episodes(planner, data, views=VIEWS, env=env, export=root)
    folder = episode_folder(root, episodes[0].scene, episodes[0].seed)
    out = tmp_path_factory.mktemp("export-viewer") / "export.html"
    result = runner.invoke(app, ["show", "--export", str(folder), "--html", str(out)])
    assert result.exit_code == 0, result.output
    assert f"wrote {out}" in result.output.replace("\n", "")
    return out, folder


def _trajectory_coverage(folder):
    rows = list(csv.DictReader(io.StringIO((folder / TRAJECTORY_FILE).read_text())))
    return [float(row["coverage"]) for row in rows if row["drone"] == "1"]


def test_export_page_shows_the_building_hits_by_view_and_the_trajectory(export_page):
    import open3d as o3d

    path, folder = export_page
    _, data = _data(path)
    cloud = o3d.t.io.read_point_cloud(str(folder / POINTS_FILE))
    view, kind = (cloud.point[key].numpy().ravel() for key in ("view", "hit_kind"))
    building = view[kind == 2]
    (panel,) = data["panels"]
    first_view = np.asarray(panel["first_view"])
    points = np.asarray(data["gt_points"]).reshape(-1, 3)
    assert data["mesh"]["triangles"] == [] and data["scene"] == folder.name.rpartition("_seed")[0]
    assert len(points) == len(first_view) == data["gt_points_in_scene"] == len(building) <= GT_POINT_BUDGET
    # The tiny episode's hits are all on the page: each view shows as many as the PLY labels with it.
    counts = [int((building == v).sum()) for v in range(1, VIEWS + 1)]
    assert np.bincount(first_view, minlength=VIEWS).tolist() == counts and np.count_nonzero(counts) > 1
    assert panel["points_through_view"] == np.cumsum(counts).tolist()
    np.testing.assert_allclose(
        np.sort(points, axis=0), np.sort(cloud.point.positions.numpy()[kind == 2], axis=0), atol=5e-4
    )
    assert panel["coverage_curve"] == pytest.approx(_trajectory_coverage(folder), abs=1e-6)
    rows = list(csv.DictReader(io.StringIO((folder / TRAJECTORY_FILE).read_text())))
    poses = [[float(row[c]) for c in ("x_m", "y_m", "z_m")] for row in rows]
    np.testing.assert_allclose(np.asarray(panel["positions"]).reshape(-1, 3), poses, atol=5e-4)


def test_export_page_subsamples_to_the_point_budget(export_page):
    _, folder = export_page
    full = export_viewer_data(folder)
    budget = len(full["panels"][0]["first_view"]) // 3
    data = export_viewer_data(folder, point_budget=budget)
    first_view = data["panels"][0]["first_view"]
    assert len(first_view) == budget == len(data["gt_points"]) // 3 and first_view == sorted(first_view)
    assert data == export_viewer_data(folder, point_budget=budget)  # seeded: the same subset each time
    shown = {tuple(p) for p in np.asarray(data["gt_points"]).reshape(-1, 3).tolist()}
    assert shown <= {tuple(p) for p in np.asarray(full["gt_points"]).reshape(-1, 3).tolist()}


def test_export_refuses_a_report_or_scene_beside_it(export_page, reports, tmp_path):
    _, folder = export_page
    out = str(tmp_path / "p.html")
    for extra in ([str(reports[0])], ["--scene", "x"]):
        result = runner.invoke(app, ["show", *extra, "--export", str(folder), "--html", out])
        lines = result.output.strip().splitlines()
        assert result.exit_code == 2 and len(lines) == 1 and "--export" in lines[0], result.output
    result = runner.invoke(app, ["show", "--export", str(tmp_path), "--html", out])
    lines = result.output.strip().splitlines()
    assert result.exit_code == 2 and len(lines) == 1 and str(tmp_path) in lines[0], result.output


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium on this machine (.ci/run installs Debian's chromium)")
def test_export_page_draws_in_a_headless_browser(export_page, tmp_path):
    from matplotlib.image import imread

    path, folder = export_page
    coverage = _trajectory_coverage(folder)
    url = f"{path.as_uri()}#view=2"
    dom = _chromium(["--dump-dom", url], tmp_path)
    assert dom.returncode == 0, dom.stderr[-2000:]
    errors = re.search(r'<pre id="errors">(.*?)</pre>', dom.stdout, re.S)
    assert errors is not None and errors.group(1) == "", errors and errors.group(1)[:2000]
    assert 'data-ready="true"' in dom.stdout and 'data-view="2"' in dom.stdout
    expected = f"after view 2: coverage ratio {100 * coverage[1]:.1f}%"  # trajectory.csv's, as the page prints it
    assert re.findall(r'class="coverage">([^<]*)<', dom.stdout) == [expected]
    shot = tmp_path / "export.png"
    result = _chromium([f"--screenshot={shot}", url], tmp_path)
    assert result.returncode == 0 and shot.exists(), result.stderr[-2000:]
    picture = imread(shot)[..., :3]
    assert _non_background(picture[picture.shape[0] // 4 :]).mean() > 0.005
