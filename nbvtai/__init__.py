"""nbvtai: next-best-view active 3D reconstruction (GenNBV) on Taichi.

Subpackages: ``geometry`` (host-side mesh work), ``sim`` (Taichi kernels), ``envs`` (the batched
environment and its PettingZoo / SB3 / Gymnasium faces), ``policies`` (GenNBV and baselines).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("nbvtai")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
