"""The pretrained keypoint detectors shipped under ``sample_data/models/<name>/`` (built by ``make models``).

A shipped model covers an object when its ``model.json`` is for that object, or is one network over several
objects whose channels include ``<object>/<keypoint>`` for every keypoint of it
(:func:`softdrone_core.keypoint_model.object_channels`). Vision flights fly the shipped model by default.

``SOFTDRONE_MODELS_DIR`` names another folder of models to use as the shipped ones (your own detectors;
the test suite points it at an empty folder so that only the tests about the shipped models fly them).
"""

from __future__ import annotations

import json
import os
import pathlib

from .keypoint_model import METADATA_FILE, object_channels
from .paths import sample_data_dir

MODELS_DIR = "models"
MODELS_ENV = "SOFTDRONE_MODELS_DIR"


def models_dir() -> pathlib.Path:
    """The folder of the shipped models (``sample_data/models``, or ``$SOFTDRONE_MODELS_DIR``)."""
    env = os.environ.get(MODELS_ENV)
    return pathlib.Path(env) if env else sample_data_dir() / MODELS_DIR


def shipped_models() -> list[pathlib.Path]:
    """``model.json`` of every shipped model, by folder name."""
    root = models_dir()
    if not root.is_dir():
        return []
    return sorted(p / METADATA_FILE for p in root.iterdir() if (p / METADATA_FILE).is_file())


def shipped_model_for(object_name: str, keypoint_names) -> pathlib.Path | None:
    """The shipped ``model.json`` that detects every keypoint of the object (one for that object alone first),
    or None. A model.json that cannot be read is skipped here; loading it for a flight reports it."""
    covering: list[tuple[int, pathlib.Path]] = []
    for path in shipped_models():
        try:
            meta = json.loads(path.read_text())
            names = list(meta["keypoint_names"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
        _, missing = object_channels(names, object_name, keypoint_names)
        if not missing:
            covering.append((0 if meta.get("object") == object_name else 1, path))
    return min(covering)[1] if covering else None
