"""PX4 backend against the PX4-compatible simulated vehicle over real UDP sockets on localhost."""

from __future__ import annotations

import signal
import socket

import pytest

from fly.app.sim_endpoint import Px4SimEndpoint, SimVehicleConfig
from fly.px4.vehicle import Px4Config, Px4Vehicle


def free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.fixture
def link():
    """(make_vehicle, make_sim): both ends on one fresh UDP port; everything closed afterwards."""
    port = free_udp_port()
    made = []

    def make_sim(**cfg) -> Px4SimEndpoint:
        sim = Px4SimEndpoint(f"udpout:127.0.0.1:{port}", config=SimVehicleConfig(**{"boot_arm_delay_s": 0.5, **cfg}))
        made.append(sim)
        return sim.start()

    def make_vehicle(allow_arm: bool = True, **cfg) -> Px4Vehicle:
        v = Px4Vehicle(f"udpin:127.0.0.1:{port}", allow_arm=allow_arm, config=Px4Config(**cfg))
        made.append(v)
        return v

    make_vehicle.port = port  # for tests that let the mission runner open the link itself
    yield make_vehicle, make_sim
    for obj in reversed(made):
        try:
            obj.close() if isinstance(obj, Px4Vehicle) else obj.stop()
        except Exception:
            pass


@pytest.fixture
def sim_vehicle_process():
    """``fly sim-vehicle`` in its own process, as PX4 SITL would be: yields ``(port, stop)``.

    ``stop()`` interrupts it (Ctrl+C) and returns what it printed, its event log included. Being another
    process, its telemetry does not share a GIL with the mission under test, as PX4's never would.
    """
    sim = SimProcess(duration_s=300)
    yield sim.port, sim.stop
    sim.stop()


class SimProcess:
    """``fly sim-vehicle`` with fault options in its own process; its output is read live (its events are
    logged as they happen), so a test can wait for one."""

    def __init__(self, *args: str, duration_s: float = 240) -> None:
        import subprocess
        import sys
        import threading
        from pathlib import Path

        self.port = free_udp_port()
        code = "import sys; from softdrone_cli.main import run_cli; sys.exit(run_cli(sys.argv[1:]))"
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-u",
                "-c",
                code,
                "fly",
                "sim-vehicle",
                "--listen",
                f"udpout:127.0.0.1:{self.port}",
                "--boot-delay",
                "0.5",
                "--duration",
                str(duration_s),
                *args,
            ],
            cwd=Path(__file__).resolve().parents[2],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            preexec_fn=_default_stop_signals,
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        if not self.wait_for("PX4-compatible simulator on", 60):
            raise RuntimeError(f"fly sim-vehicle did not start: {self.text()}")

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)

    def text(self) -> str:
        return "".join(self.lines)

    def wait_for(self, words: str, timeout_s: float) -> bool:
        import time

        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if words in self.text():
                return True
            if self.proc.poll() is not None and not self._reader.is_alive():
                return words in self.text()
            time.sleep(0.05)
        return False

    def stop(self) -> str:
        """Ctrl+C it; returns everything it printed (its event log and final state last)."""
        import subprocess

        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.lines.append(f"[test harness: no exit 15 s after SIGINT; {_signal_state(self.proc.pid)}]\n")
                self.proc.kill()
                self.proc.wait()
        self._reader.join(timeout=5)
        return self.text()


def _default_stop_signals() -> None:
    """In the sim-vehicle child: SIGINT / SIGTERM unblocked and at their default action. A child inherits the
    signal mask and ignored signals of the process that starts it; in a full xdist run the worker's state left
    Ctrl+C without effect on the child (19 fault tests found no 'final state', while tests/px4 alone passed;
    which earlier test changes it was not found)."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _signal_state(pid: int) -> str:
    try:
        from pathlib import Path

        status = Path(f"/proc/{pid}/status").read_text().splitlines()
    except OSError:
        return "no /proc status"
    return "; ".join(ln for ln in status if ln.startswith(("SigBlk", "SigIgn", "SigCgt", "State")))


@pytest.fixture
def fault_sim():
    """``fault_sim("--link-drop-at", "2")`` starts a sim-vehicle process; all are stopped afterwards."""
    made: list[SimProcess] = []

    def make(*args: str) -> SimProcess:
        made.append(SimProcess(*args))
        return made[-1]

    yield make
    for s in made:
        s.stop()
