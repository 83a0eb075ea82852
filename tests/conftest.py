"""Shared test fixtures. Stage-specific fixtures live in tests/<stage>/conftest.py."""

import os

import numpy as np
import pytest

os.environ.setdefault("SOFTDRONE_PROGRESS", "0")
os.environ.setdefault("OMP_NUM_THREADS", "1")
# Flights here fly oracle keypoints unless a test asks for a model: the shipped detectors (sample_data/models)
# render and run a network every frame, which the tests of the rest of the chain do not need. The tests about
# the shipped models use the `shipped_models` fixture (the real folder).
_OURS = "SOFTDRONE_TEST_EMPTY_MODELS_DIR"  # set with it: xdist workers inherit both, and know it is not the caller's
_CALLER_MODELS_DIR = None if os.environ.get(_OURS) else os.environ.get("SOFTDRONE_MODELS_DIR")
if _CALLER_MODELS_DIR is None and not os.environ.get(_OURS):
    import tempfile

    os.environ["SOFTDRONE_MODELS_DIR"] = os.environ[_OURS] = tempfile.mkdtemp(prefix="softdrone-no-models-")


@pytest.fixture
def shipped_models(monkeypatch):
    """The shipped-model folder (sample_data/models, or the caller's SOFTDRONE_MODELS_DIR) for this test: the
    listed model.json files; skips when none is built."""
    from softdrone_core.shipped_models import models_dir
    from softdrone_core.shipped_models import shipped_models as listed

    if _CALLER_MODELS_DIR is None:
        monkeypatch.delenv("SOFTDRONE_MODELS_DIR")
    else:
        monkeypatch.setenv("SOFTDRONE_MODELS_DIR", _CALLER_MODELS_DIR)
    found = listed()
    if not found:
        pytest.skip(f"no shipped models under {models_dir()} (make models)")
    return found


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


# the fault-injection suite's verdict line (issue 16): here, not in tests/px4/conftest.py, so that the xdist
# controller of `pytest tests` loads it too

_FAULT_SUITE = "test_px4_fault_injection.py"
_fault_results: dict[str, str] = {}


def pytest_runtest_logreport(report):
    """Collects the fault-injection suite's verdicts (on the xdist controller too) for the summary line."""
    if _FAULT_SUITE in report.nodeid and (report.when == "call" or report.outcome != "passed"):
        if report.when == "call" or report.nodeid not in _fault_results:
            _fault_results[report.nodeid] = report.outcome


def pytest_terminal_summary(terminalreporter):
    if _fault_results:
        safe = sum(1 for v in _fault_results.values() if v == "passed")
        terminalreporter.write_line(
            f"fault injection over MAVLink (tests/px4/{_FAULT_SUITE}): {safe}/{len(_fault_results)} safe"
        )
