"""Where the built-in sample data lives (``sample_data/`` at the repository root).

``SOFTDRONE_SAMPLE_DATA`` overrides the location (for installs outside a clone).
"""

from __future__ import annotations

import os
import pathlib

from .errors import InputError


def sample_data_dir() -> pathlib.Path:
    env = os.environ.get("SOFTDRONE_SAMPLE_DATA")
    if env:
        return pathlib.Path(env)
    return pathlib.Path(__file__).resolve().parent.parent / "sample_data"


def sample_path(*parts: str) -> pathlib.Path:
    """Path of a file in the sample data; a clear error if it is missing."""
    p = sample_data_dir().joinpath(*parts)
    if not p.exists():
        raise InputError(f"sample data file not found: {p} (set SOFTDRONE_SAMPLE_DATA to the sample_data folder)")
    return p
