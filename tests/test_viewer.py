"""nbv show --html: the self-contained 3-D page of replayed episodes, its data, and the page in a real browser."""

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
from nbvtai.reporting.reports import read_report, write_report
from nbvtai.reporting.viewer import (
    ASSETS,
    BACKGROUND_COLOUR,
    SIZE_BUDGET_BYTES,
    THREE_REVISION,
    TRIANGLE_BUDGET,
    decimated_mesh,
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
