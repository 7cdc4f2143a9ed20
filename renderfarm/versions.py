"""The versions that determine a frame's pixels (recorded in fingerprints, EXR headers and goldens)."""

import functools
import os
import sys

__version__ = "0.1.0"


def _dist_info_version(package: str) -> str | None:
    """The version in an installed wheel's `<name>-<version>.dist-info` folder name (PEP 427):
    what importlib.metadata would read, without its import and METADATA parsing (25-40 ms,
    paid before the farm's workers start)."""
    prefix = package.replace("-", "_").lower() + "-"
    for entry in sys.path:
        try:
            names = os.listdir(entry or ".")
        except OSError:
            continue
        for name in names:
            if name.endswith(".dist-info") and name.lower().startswith(prefix):
                return name[len(prefix):-len(".dist-info")]
    return None


@functools.cache  # installed versions do not change while a process runs
def _versions() -> tuple[tuple[str, str], ...]:
    out = {"render-anim": __version__}
    for package in ("mitsuba", "drjit", "pyoidn"):
        found = _dist_info_version(package)
        if found is None:  # an egg or another layout: ask importlib.metadata
            from importlib.metadata import PackageNotFoundError, version

            try:
                found = version(package)
            except PackageNotFoundError:
                found = "missing"
        out[package] = found
    return tuple(out.items())


def versions() -> dict[str, str]:
    """The versions that determine a frame's pixels: render-anim, Mitsuba, drjit and the denoiser
    (pyoidn), read from the installed metadata (no import)."""
    return dict(_versions())
