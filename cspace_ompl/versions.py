"""Versions of cspace_ompl and of the libraries its results depend on.

One list for every result file that records what produced it: map files (``maps/io.py``),
benchmark CSV headers and OMPL benchmark logs (``bench/``). It imports nothing of cspace_ompl at
module level, so every layer may use it.
"""

from __future__ import annotations

import importlib.metadata
import platform

__all__ = ["LIBRARIES", "library_versions", "own_version", "package_version"]

#: Key in the result files -> the distributions that provide it, tried in order.
LIBRARIES: dict[str, tuple[str, ...]] = {
    "ompl": ("ompl",),
    "pinocchio": ("pin",),
    "coal": ("coal", "coal-library"),
    "fcl": ("python-fcl",),
    "numpy": ("numpy",),
    "scipy": ("scipy",),
    "example-robot-data": ("example-robot-data",),
    "matplotlib": ("matplotlib",),
}


def package_version(*dists: str) -> str | None:
    """The installed version of the first of ``dists`` that is installed (None: none is)."""
    for dist in dists:
        try:
            return importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            continue
    return None


def own_version() -> str:
    """cspace_ompl's version: the package's ``__version__``, else the installed distribution's."""
    from . import __version__

    return str(__version__ or package_version("cspace-ompl") or "unknown")


def library_versions() -> dict[str, str | None]:
    """Python, cspace_ompl and every library of :data:`LIBRARIES` (None: not installed)."""
    out: dict[str, str | None] = {"python": platform.python_version(),
                                  "cspace_ompl": own_version()}
    out.update({key: package_version(*dists) for key, dists in LIBRARIES.items()})
    return out
