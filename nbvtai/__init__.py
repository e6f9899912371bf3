"""nbvtai: next-best-view active 3D reconstruction (GenNBV) on Taichi.

Subpackages: ``geometry`` (host-side mesh work), ``sim`` (Taichi kernels), ``envs`` (the batched
environment and its PettingZoo / SB3 / Gymnasium faces), ``policies`` (GenNBV and baselines),
``data`` (datasets and their recipes), ``workflows`` (training, experiments, evaluation, imitation, Ray
scale-out) and ``reporting`` (reports, tables, plots, pictures of episodes and datasets). The root keeps
the foundations every layer uses: ``config``, ``files``, ``backend`` and ``metrics``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("nbvtai")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
