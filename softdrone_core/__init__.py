"""Shared vocabulary of the softdrone toolchain.

Small and stage-agnostic: rigid transforms, the camera model, object models,
frame conventions, config loading, atomic output helpers and the file formats
that connect the stages (COCO dataset, flight log schema).
"""

__all__ = ["__version__"]
__version__ = "0.1.0"
