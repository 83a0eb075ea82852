"""The installed softdrone version, recorded in every output a stage writes (provenance)."""

from __future__ import annotations

from functools import lru_cache


@lru_cache(maxsize=1)
def softdrone_version() -> str:
    """``importlib.metadata``'s version of the ``softdrone`` distribution, or ``unknown`` when it is not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("softdrone")
    except PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown"
