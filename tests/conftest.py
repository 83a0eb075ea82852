"""Shared test fixtures. Stage-specific fixtures live in tests/<stage>/conftest.py."""

import os

import numpy as np
import pytest

os.environ.setdefault("SOFTDRONE_PROGRESS", "0")
os.environ.setdefault("OMP_NUM_THREADS", "1")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def cli(capsys):
    """Run the softdrone CLI in-process: ``code, out, err = cli("annotate", "inspect", bag)``."""
    from softdrone_cli.main import run_cli

    def _run(*args):
        code = run_cli([str(a) for a in args])
        captured = capsys.readouterr()
        return code, captured.out, captured.err

    return _run
