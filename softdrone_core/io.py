"""Atomic outputs: a result appears complete or not at all.

* :func:`atomic_output_dir` - build a directory under a temporary sibling name,
  rename it into place on success, delete it on failure. An existing output is
  refused unless ``overwrite=True`` (then replaced only after the new one is done).
* :func:`atomic_write_text` / :func:`atomic_write_bytes` - temp file + ``os.replace``.
"""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
import shutil
import tempfile
from typing import Any, Iterator

import yaml

from .errors import OutputExistsError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _normal_mode(path: pathlib.Path, is_dir: bool) -> None:
    """mkdtemp/mkstemp create 0700/0600; give results the permissions of a normal mkdir/open."""
    os.chmod(path, (0o777 if is_dir else 0o666) & ~_umask())


def check_output(path: str | pathlib.Path, overwrite: bool) -> pathlib.Path:
    """Refuse an existing output without ``overwrite`` (one clear line)."""
    p = pathlib.Path(path)
    if p.exists() and not overwrite:
        raise OutputExistsError(f"output exists: {p} (pass --overwrite to replace it)")
    return p


@contextlib.contextmanager
def atomic_output_dir(path: str | pathlib.Path, overwrite: bool = False) -> Iterator[pathlib.Path]:
    """Yield a temporary directory that becomes ``path`` when the block succeeds."""
    final = check_output(path, overwrite)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{final.name}.partial-", dir=final.parent))
    _normal_mode(tmp, is_dir=True)
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if final.exists():
        old = final.parent / f".{final.name}.old-{os.getpid()}"
        os.replace(final, old)
        os.replace(tmp, final)
        shutil.rmtree(old, ignore_errors=True) if old.is_dir() else old.unlink(missing_ok=True)
    else:
        os.replace(tmp, final)


def atomic_write_bytes(path: str | pathlib.Path, data: bytes, overwrite: bool = True) -> pathlib.Path:
    p = check_output(path, overwrite)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", dir=p.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        _normal_mode(pathlib.Path(tmp), is_dir=False)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return p


def atomic_write_text(path: str | pathlib.Path, text: str, overwrite: bool = True) -> pathlib.Path:
    return atomic_write_bytes(path, text.encode("utf-8"), overwrite)


def write_json(path: str | pathlib.Path, obj: Any, overwrite: bool = True) -> pathlib.Path:
    return atomic_write_text(path, json.dumps(obj, indent=2, default=_json_default) + "\n", overwrite)


def write_yaml(path: str | pathlib.Path, obj: Any, overwrite: bool = True) -> pathlib.Path:
    return atomic_write_text(path, yaml.safe_dump(obj, sort_keys=False), overwrite)


def _json_default(o: Any) -> Any:
    if hasattr(o, "tolist"):
        return o.tolist()
    if isinstance(o, pathlib.Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
