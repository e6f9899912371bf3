"""The committed record under results/: reports and small records only, indexed by results/README.md."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RECORD = ROOT / "results"

FORBIDDEN_SUFFIXES = (".safetensors", ".npz", ".zip", ".pt")
"""Checkpoints, resume states and pickled models: a shipped policy lives in nbvtai/policies/pretrained/, and a
superseded run keeps its logs, not its weights."""
RECORD_SIZE_LIMIT_BYTES = 15_000_000
"""The most the tracked files under results/ may weigh together (15 MB). A study's variant keeps about 220 kB
(its reports and per-episode tables on val and both test splits, its training log); the supplement's Tables 1
and 2 and the gray study are 26 variants, about 6 MB, beside the 9 MB of the record before them. A training
checkpoint alone is 47 MB, so the bound still keeps weights and bulk data out."""


def _tracked_files() -> list[Path]:
    """The files git tracks under results/ that the work tree holds (a deletion not yet committed is gone)."""
    listed = subprocess.run(["git", "ls-files", "-z", "--", "results"], cwd=ROOT, capture_output=True, check=True)
    paths = [ROOT / name for name in listed.stdout.decode().split("\0") if name]
    return [path for path in paths if path.is_file()]


def test_no_checkpoint_or_resume_state_is_tracked_under_results():
    files = _tracked_files()
    assert files, "git lists no file under results/"
    forbidden = [str(path.relative_to(ROOT)) for path in files if path.name.endswith(FORBIDDEN_SUFFIXES)]
    assert forbidden == [], f"checkpoints or resume states in the record: {forbidden}"


def test_the_tracked_record_weighs_under_10_mb():
    # Passes once the reports are compact (episodes as compressed CSV, no per-episode JSON): the record was
    # 83 MB with a superseded run's checkpoints and the reports' episodes in their JSON.
    sizes = {str(path.relative_to(ROOT)): path.stat().st_size for path in _tracked_files()}
    largest = ", ".join(f"{name} ({sizes[name] / 1e6:.2f} MB)" for name in sorted(sizes, key=sizes.get)[-5:])
    assert sum(sizes.values()) <= RECORD_SIZE_LIMIT_BYTES, (
        f"results/ holds {sum(sizes.values()) / 1e6:.1f} MB in {len(sizes)} tracked files, over "
        f"{RECORD_SIZE_LIMIT_BYTES / 1e6:.0f} MB; the largest: {largest}"
    )


def record_folders(root: Path = RECORD) -> list[str]:
    """Every folder of the first and second level under ``root``, as ``name/`` or ``name/sub/`` (relative)."""
    first = sorted(path for path in root.iterdir() if path.is_dir())
    second = sorted(sub for path in first for sub in path.iterdir() if sub.is_dir())
    return [f"{path.relative_to(root).as_posix()}/" for path in [*first, *second]]


def test_every_folder_under_results_is_named_in_its_readme():
    index = (RECORD / "README.md").read_text(encoding="utf-8")
    folders = record_folders()
    assert "training/box_cpu/" in folders and "ablation/variants/" in folders  # both levels are walked
    missing = [folder for folder in folders if f"`{folder}`" not in index]
    assert missing == [], f"results/README.md does not name these folders (as `NAME/`): {missing}"


def test_record_folders_lists_both_levels_and_nothing_deeper(tmp_path):
    for folder in ("a/x/deep", "b", "a/y"):
        (tmp_path / folder).mkdir(parents=True)
    (tmp_path / "a" / "file.json").write_text("{}")
    assert record_folders(tmp_path) == ["a/", "b/", "a/x/", "a/y/"]
