"""The installed version of a distribution, read without importing importlib.metadata (issue 13).

:func:`installed_version` answers as ``importlib.metadata.version`` does for the usual installation (a
``.dist-info`` or ``.egg-info`` folder on ``sys.path``), reading its ``Version`` header directly, and falls
back to importlib.metadata for anything else. Used by the manifest (``observers``) and by the exit policy
(``process_exit``), which thus spare every command importing importlib.metadata and its email parser.
"""

from __future__ import annotations

import functools
import os
import re
import sys

__all__ = ["installed_version", "installed_version_tuple"]

_DIST_NAME = re.compile(r"[-_.]+")


def _metadata_version(info: str) -> str | None:
    """The ``Version`` header of a ``.dist-info``/``.egg-info`` folder's METADATA or PKG-INFO (or of an
    ``.egg-info`` file), or None when it has none or cannot be read."""
    candidates = [os.path.join(info, "METADATA"), os.path.join(info, "PKG-INFO")] if os.path.isdir(info) else [info]
    for path in candidates:
        try:
            with open(path, encoding="utf-8") as f:
                for line in f:
                    if not line.strip():      # the end of the headers
                        return None
                    if line[:8].lower() == "version:":
                        return line[8:].lstrip(" \t").rstrip("\r\n")
        except FileNotFoundError:
            continue
        except (OSError, UnicodeDecodeError):
            return None
        return None
    return None


@functools.cache
def installed_version(pkg: str) -> str | None:
    """The installed version of distribution ``pkg`` (as ``importlib.metadata.version``), or None.

    The first ``<name>-*.dist-info`` or ``.egg-info`` along ``sys.path`` (in the order of each folder's
    listing), as importlib.metadata searches; its Version header read here, which spares the manifest at the
    run's start importing importlib.metadata and its email parser (~15 ms; issue 13). Anything else (a zip
    or egg on the path, no Version header, a distribution found nowhere) is left to importlib.metadata.
    """
    wanted = _DIST_NAME.sub("_", pkg).lower()
    for entry in sys.path:
        root = entry or "."
        if root.lower().endswith(".egg") or os.path.isfile(root):
            break                              # an egg or a zip: importlib.metadata's own search
        children = _listing(root)
        for child in children:
            low = child.lower()
            if low.endswith((".dist-info", ".egg-info")) and \
                    _DIST_NAME.sub("_", low.rpartition(".")[0].partition("-")[0]) == wanted:
                found = _metadata_version(os.path.join(root, child))
                if found is not None:
                    return found
                return _importlib_version(pkg)
    return _importlib_version(pkg)


def _listing(root: str) -> list[str]:
    """``os.listdir(root)`` (empty when it cannot be read), remembered while the folder's mtime stays the same."""
    try:
        mtime = os.stat(root).st_mtime_ns
        seen = _LISTINGS.get(root)
        if seen is None or seen[0] != mtime:
            seen = _LISTINGS[root] = (mtime, os.listdir(root))
    except OSError:
        return []
    return seen[1]


_LISTINGS: dict[str, tuple[int, list[str]]] = {}


def _importlib_version(pkg: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(pkg)
    except (metadata.PackageNotFoundError, KeyError):  # KeyError: no Version field (importlib_metadata >= 5)
        return None


def installed_version_tuple(pkg: str) -> tuple[int, ...] | None:
    """The first three numeric parts of :func:`installed_version` (``"2026.11.0"`` -> ``(2026, 11, 0)``, a part's
    digits only: ``"0rc1"`` -> 0), for the version gates of the workarounds; None when not installed."""
    text = installed_version(pkg)
    if text is None:
        return None
    parts = []
    for p in text.split(".")[:3]:
        digits = "".join(ch for ch in p if ch.isdigit())
        parts.append(int(digits) if digits else 0)
    return tuple(parts)
