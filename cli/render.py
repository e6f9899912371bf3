"""``nbv render``: render one view of a mesh file or a preprocessed scene folder to .npz (and .png)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import typer

from nbvtai.files import write_atomically, write_npz_atomically

from .app import EXIT_FAILED, app, console, fail


def _write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` to ``path`` atomically (:func:`nbvtai.files.write_npz_atomically`)."""
    write_npz_atomically(path, arrays)


def _write_png(path: Path, depth: np.ndarray, gray: np.ndarray, far_m: float) -> None:
    """Depth (colour-mapped, metres) beside the grayscale view, atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (left, right) = plt.subplots(1, 2, figsize=(10, 4.6), constrained_layout=True)
    shown = np.ma.masked_equal(depth, 0.0)  # no hit: drawn in the background colour
    image = left.imshow(shown, cmap="turbo", vmin=0.0, vmax=min(float(depth.max()) or far_m, far_m))
    left.set_title("depth (m)")
    figure.colorbar(image, ax=left, shrink=0.85)
    right.imshow(gray, cmap="gray", vmin=0, vmax=255)
    right.set_title("grayscale")
    for axis in (left, right):
        axis.set_xticks([])
        axis.set_yticks([])
    try:
        write_atomically(path, lambda tmp: figure.savefig(tmp, dpi=100, format="png"))
    finally:
        plt.close(figure)


def _write_rgb_png(path: Path, rgb: np.ndarray) -> None:
    """The RGB view as a plain H x W picture, atomically."""
    from PIL import Image

    write_atomically(path, lambda tmp: Image.fromarray(rgb, mode="RGB").save(tmp, format="png"))


@app.command()
def render(
    source: Path = typer.Argument(
        ..., help="A mesh file (OBJ, PLY, STL, OFF, GLB, npz) or a scene folder with mesh.npz."
    ),
    pose: tuple[float, float, float, float, float] = typer.Option(
        ..., "--pose", help="Camera pose X Y Z (metres) PITCH YAW (degrees; pitch 90 looks straight down)."
    ),
    out: Path = typer.Option(..., "--out", help="Output .npz with depth, hit_kind and gray."),
    png: Path | None = typer.Option(None, "--png", help="Also write a picture: depth beside grayscale."),
    rgb_png: Path | None = typer.Option(
        None,
        "--rgb-png",
        help="Also render the colour view (textures in colour) and write it as a PNG; adds rgb to --out.",
    ),
    width: int = typer.Option(400, help="Image width in pixels."),
    height: int = typer.Option(400, help="Image height in pixels."),
    fov: float = typer.Option(90.0, "--fov", help="Horizontal field of view in degrees."),
    normalize: bool = typer.Option(True, help="Rescale a raw mesh as `nbv preprocess` does (15 x 15 x 8 m)."),
    up_axis: str = typer.Option("z", help="Up axis of a raw mesh file: x, y or z."),
    arch: str = typer.Option("auto", help="Taichi arch: auto, cpu, cuda or vulkan."),
) -> None:
    """Render one view: z-depth (m), hit kind (0 sky, 1 ground, 2 building) and grayscale, same resolution."""
    from nbvtai import backend
    from nbvtai.geometry.mesh import MeshError, load_mesh
    from nbvtai.sim import Renderer, SceneBank
    from nbvtai.sim.frame import HIT_BUILDING, HIT_GROUND, HIT_SKY

    x, y, z, pitch_deg, yaw_deg = pose
    if not all(math.isfinite(v) for v in pose):
        raise fail(f"--pose: values must be finite, got {pose}")
    if width < 1 or height < 1 or not 0.0 < fov < 180.0:
        raise fail(f"--width/--height/--fov: need positive sizes and 0 < fov < 180, got {width} x {height}, {fov}")
    if up_axis not in ("x", "y", "z"):
        raise fail(f"--up-axis: must be x, y or z, got {up_axis!r}")
    if out.suffix != ".npz":
        raise fail(f"{out}: the output must end in .npz")
    if not out.parent.is_dir():
        raise fail(f"{out}: the folder {out.parent} does not exist")
    for picture in (png, rgb_png):
        if picture is not None and not picture.parent.is_dir():
            raise fail(f"{picture}: the folder {picture.parent} does not exist")
    try:
        if source.is_dir():
            scene_mesh = source / "mesh.npz"
            if not scene_mesh.is_file():
                raise fail(f"{source}: a scene folder needs mesh.npz (from `nbv preprocess`)")
            mesh = load_mesh(scene_mesh, normalize=False)  # preprocessed scenes are in the world frame already
        else:
            mesh = load_mesh(source, up_axis=up_axis, normalize=normalize)
    except MeshError as error:
        raise fail(str(error)) from error
    try:
        backend.init(arch)
    except backend.BackendError as error:
        raise fail(str(error)) from error
    # One square render of side max(W, H) at the depth image's focal length, cropped to H x W, gives
    # the grayscale view at the same resolution as the depth image (the renderer's views are square).
    side = max(width, height)
    focal_px = (width / 2.0) / math.tan(math.radians(fov) / 2.0)
    square_fov = math.degrees(2.0 * math.atan((side / 2.0) / focal_px))
    renderer = Renderer(
        SceneBank([mesh]), width=side, height=side, fov_deg=square_fov, gray_size=side, rgb=rgb_png is not None
    )
    poses = np.array([[[x, y, z, math.radians(pitch_deg), math.radians(yaw_deg)]]], dtype=np.float32)
    frame = renderer.render(poses, [0])
    top, left = (side - height) // 2, (side - width) // 2  # exact when W and H have the same parity
    crop = (slice(top, top + height), slice(left, left + width))
    depth, hits, gray = (frame[name][0, 0][crop] for name in ("depth", "hit_kind", "gray"))
    arrays = {"depth": depth, "hit_kind": hits, "gray": gray, "pose": poses[0, 0]}
    if rgb_png is not None:
        arrays["rgb"] = frame["rgb"][0, 0][crop]
    try:
        _write_npz(out, arrays)
        if png is not None:
            _write_png(png, depth, gray, renderer.far)
        if rgb_png is not None:
            _write_rgb_png(rgb_png, arrays["rgb"])
    except OSError as error:
        raise fail(f"{error.filename or out}: cannot write ({error.strerror or error})", EXIT_FAILED) from error
    console.print(
        f"rendered {mesh.name} ({mesh.num_triangles} triangles): {width} x {height}, "
        f"building {np.mean(hits == HIT_BUILDING):.1%}, ground {np.mean(hits == HIT_GROUND):.1%}, "
        f"sky {np.mean(hits == HIT_SKY):.1%} -> {out}"
    )
