"""Thumbnail grid of a dataset's buildings, rendered with nbvtai's own ray tracer (``nbv preprocess --preview``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from nbvtai.data import Dataset
from nbvtai.geometry.camera import look_at_pose
from nbvtai.reporting.plotting import save_figure


def preview_poses(bounds: np.ndarray, fov_deg: float) -> np.ndarray:
    """(K, 5) float32 poses that frame each scene's bounding box (K, 2, 3) from the south-east, above."""
    lo, hi = bounds[:, 0].astype(np.float64), bounds[:, 1].astype(np.float64)
    centre = 0.5 * (lo + hi)
    radius = 0.5 * np.linalg.norm(hi - lo, axis=1)
    # Far enough that the bounding sphere fits the field of view, with 10 % room.
    distance = 1.1 * radius / np.sin(np.radians(fov_deg) / 2.0)
    direction = np.array([0.62, -0.62, 0.48])
    direction /= np.linalg.norm(direction)
    positions = centre + distance[:, None] * direction
    return np.stack([look_at_pose(p, c) for p, c in zip(positions, centre)]).astype(np.float32)


def write_preview(
    dataset_dir: str | Path, png_path: str | Path, max_scenes: int = 32, size_px: int = 160, columns: int = 8
) -> Path:
    """Render up to ``max_scenes`` scenes of a dataset as grayscale thumbnails and save them as one PNG grid.

    Args:
        dataset_dir: a preprocessed dataset folder.
        png_path: the picture to write.
        max_scenes: thumbnails at most (taken evenly over the training then the test split).
        size_px: side of a thumbnail in pixels.
        columns: thumbnails per row.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from nbvtai.sim import Renderer, SceneBank

    data = Dataset(dataset_dir)
    names: list[tuple[str, str]] = []
    for split in data.splits:
        names += [(split, n) for n in data.scenes(split)]
    if len(names) > max_scenes:
        names = [names[i] for i in np.linspace(0, len(names) - 1, max_scenes).round().astype(int)]
    meshes = [data.load_mesh(name) for _, name in names]
    bank = SceneBank(meshes)
    fov_deg = 50.0
    renderer = Renderer(bank, width=8, height=8, fov_deg=fov_deg, gray_size=size_px)
    poses = preview_poses(np.asarray(bank.bounds), fov_deg)
    gray = renderer.render(poses[:, None, :], np.arange(len(meshes)))["gray"][:, 0]
    rows = int(np.ceil(len(meshes) / columns))
    figure, axes = plt.subplots(rows, columns, figsize=(2.0 * columns, 2.15 * rows), squeeze=False)
    for axis in axes.flat:
        axis.axis("off")
    for axis, image, (split, name) in zip(axes.flat, gray, names):
        axis.imshow(image, cmap="gray", vmin=0, vmax=255)
        axis.set_title(f"{name.removeprefix('house_')} ({split})", fontsize=7)
    return save_figure(figure, png_path, dpi=100)
