"""Shared CLI helpers: console output, parsing small option formats into values.

Command modules use these and call the stages; no stage logic lives here.
"""

from __future__ import annotations

import pathlib

from rich.console import Console

from softdrone_core.errors import InputError

console = Console(soft_wrap=True)  # never wrap: paths and outcomes are copied and parsed
err_console = Console(stderr=True, soft_wrap=True)


def parse_floats(text: str, n: int | None = None, what: str = "value") -> list[float]:
    """'1,2,3' -> [1.0, 2.0, 3.0]; a clear error naming ``what`` otherwise."""
    try:
        vals = [float(x) for x in text.split(",") if x.strip() != ""]
    except ValueError:
        raise InputError(f"{what}: expected comma-separated numbers, got '{text}'") from None
    if n is not None and len(vals) != n:
        raise InputError(f"{what}: expected {n} comma-separated numbers, got '{text}'")
    return vals


def parse_size(text: str, what: str = "size") -> tuple[int, int]:
    """'912x256' -> (912, 256)."""
    try:
        a, b = text.lower().split("x")
        w, h = int(a), int(b)
        if w <= 0 or h <= 0:
            raise ValueError
    except ValueError:
        raise InputError(f"{what}: expected WIDTHxHEIGHT with positive integers (e.g. 912x256), got '{text}'") from None
    return w, h


def parse_list(text: str) -> list[str]:
    return [x.strip() for x in text.split(",") if x.strip()]


def existing_path(path: pathlib.Path, what: str = "input") -> pathlib.Path:
    if not path.exists():
        raise InputError(f"{what} not found: {path}")
    return path


def print_outputs(title: str, paths: dict[str, pathlib.Path | str]) -> None:
    console.print(f"[bold]{title}[/bold]", soft_wrap=True, highlight=False)
    for k, v in paths.items():
        # never wrap: paths are copied from here
        console.print(f"  {k}: {v}", soft_wrap=True, highlight=False, markup=False)
