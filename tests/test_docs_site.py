"""The docs site (``mkdocs.yml``, ``docs/``) builds with warnings as errors, and a broken link or anchor fails it.

The build is MkDocs in strict mode: a link to a missing page, a missing anchor or a docstring that the API
reference's reader (griffe, through mkdocstrings) cannot match to its signature is a warning, and so an
error. The docstring dialect extension of the API reference (``docs/api/docstring_dialect.py``) is checked
on hand-written docstrings.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

REPOSITORY = Path(__file__).resolve().parent.parent
MKDOCS = Path(sys.executable).parent / "mkdocs"
"""The mkdocs of the environment that runs the tests (the ``dev`` extra installs it)."""


def build_site(project: Path, site: Path) -> subprocess.CompletedProcess[str]:
    """``mkdocs build --strict`` of ``project``'s ``mkdocs.yml`` into ``site``, run from ``project``."""
    assert MKDOCS.is_file(), f"{MKDOCS}: no mkdocs in this environment; install the dev extra (pip install -e '.[dev]')"
    return subprocess.run(
        [str(MKDOCS), "build", "--strict", "--config-file", str(project / "mkdocs.yml"), "--site-dir", str(site)],
        cwd=project,
        capture_output=True,
        text=True,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},  # the theme's notice about its successor is no warning
    )


def load_dialect():
    path = REPOSITORY / "docs" / "api" / "docstring_dialect.py"
    spec = importlib.util.spec_from_file_location("docstring_dialect", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_site_builds_with_warnings_as_errors(tmp_path):
    result = build_site(REPOSITORY, tmp_path / "site")
    assert result.returncode == 0, f"mkdocs build --strict failed:\n{result.stderr}"
    for page in ("index.html", "guide/training/index.html", "studies/index.html", "paper/index.html"):
        assert (tmp_path / "site" / page).is_file(), page
    sim = (tmp_path / "site" / "api" / "sim" / "index.html").read_text(encoding="utf-8")
    assert "nbvtai.sim.raycast.Renderer" in sim  # the API reference holds the package's submodules
    assert ":class:" not in sim  # Sphinx roles became code spans


@pytest.mark.parametrize(
    ("link", "named"),
    [("no_such_page.md", "no_such_page.md"), ("../design.md#no-such-heading", "no-such-heading")],
    ids=["missing page", "missing anchor"],
)
def test_a_planted_broken_link_fails_the_build(tmp_path, link, named):
    project = tmp_path / "project"
    project.mkdir()
    # The copy's config leaves out the API reference's plugin, which takes most of a build: its ``:::`` blocks
    # stay plain text, and the links, the anchors and strict mode are the real file's.
    config = yaml.safe_load((REPOSITORY / "mkdocs.yml").read_text(encoding="utf-8"))
    config["plugins"] = [plugin for plugin in config["plugins"] if "mkdocstrings" not in plugin]
    (project / "mkdocs.yml").write_text(yaml.safe_dump(config), encoding="utf-8")
    shutil.copytree(REPOSITORY / "docs", project / "docs")
    install = project / "docs" / "guide" / "install.md"
    install.write_text(install.read_text(encoding="utf-8") + f"\nSee [this]({link}).\n")

    result = build_site(project, tmp_path / "site")
    assert result.returncode != 0
    assert "guide/install.md" in result.stderr and named in result.stderr, result.stderr


def test_grouped_arguments_become_one_item_each():
    dialect = load_dialect()
    docstring = "\n".join(
        [
            "Render views.",
            "",
            "Args:",
            "    bank: the scenes.",
            "    width, height: image size in pixels.",
            "    near, far: z-depth range in metres; hits outside it",
            "        read as no hit.",
            "    rgb: colour too.",
            "",
            "Returns:",
            "    a, b: not arguments, kept as written.",
            "",
            "Text after the sections, x, y: kept.",
        ]
    )
    # Each grouped line becomes one line per name with the group's text (and its continuation); the rest stays.
    expected = docstring.replace(
        "    width, height: image size in pixels.",
        "    width: image size in pixels.\n    height: image size in pixels.",
    ).replace(
        "    near, far: z-depth range in metres; hits outside it\n        read as no hit.",
        "    near: z-depth range in metres; hits outside it\n        read as no hit.\n"
        "    far: z-depth range in metres; hits outside it\n        read as no hit.",
    )
    assert expected.count("\n") == docstring.count("\n") + 3
    assert dialect.split_grouped_arguments(docstring) == expected


def test_overrides_group_with_stars_and_sphinx_roles_become_code():
    dialect = load_dialect()
    assert dialect.split_grouped_arguments("Args:\n    dataset, **overrides: as for X.") == (
        "Args:\n    dataset: as for X.\n    **overrides: as for X."
    )
    assert dialect.roles_as_code("a :class:`SceneBank`, :mod:`~nbvtai.data.params` and :func:`f`") == (
        "a `SceneBank`, `params` and `f`"
    )
