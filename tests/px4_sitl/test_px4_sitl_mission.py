"""The grasp mission against real PX4 SITL (SIH quadrotor): success per speed and moving targets with the
external-pose (mocap) set-up, an honest flight on SIH's own GPS estimate, PX4's own failsafes under injected
faults, and analyze on the ULogs PX4 wrote. Marked px4_sitl (needs PX4_SITL_DIR)."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from fly.app.px4_flight import run_px4_mission
from softdrone_core.flightlog import read_flight

TARGET = [2.0, 0.0, 0.0, 0.0]  # issue 17's virtual target, 2 m east of take-off on the floor
ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


def _silent(_):
    pass


def _ulog_topic(path, name):
    from pyulog import ULog

    u = ULog(str(path), [name])
    return next(d.data for d in u.data_list if d.name == name and d.multi_id == 0)


def _nav_states(path) -> list[int]:
    st = _ulog_topic(path, "vehicle_status")
    out = []
    for n in st["nav_state"]:
        if not out or out[-1] != int(n):
            out.append(int(n))
    return out


NAV_POSCTL, NAV_AUTO_LOITER, NAV_AUTO_RTL, NAV_OFFBOARD, NAV_AUTO_LAND = 2, 4, 5, 14, 18  # vehicle_status.nav_state
PX4_FAILSAFE_MODES = {NAV_POSCTL, NAV_AUTO_LOITER, NAV_AUTO_RTL, NAV_AUTO_LAND}


HONEST_FAILURES = ("did not settle", "tracking error", "grasp missed:")


def test_on_sih_gps_the_mission_flies_lands_and_judges_honestly(px4_sitl, tmp_path):
    """On SIH's own GPS/baro/IMU estimate EKF2 holds PX4 0.1-0.25 m RMS about its setpoint at the observation and
    aligned start (0.35 m/s of reported speed), even with the grasp's position tuning (benchmarks/RESULTS.md): more
    than the 5.1 cm lateral bound allows, so no grasp can be promised there; the grasp set-up is the external pose,
    as on the paper's drone (the mocap tests below). What this set-up must still give: a full flight that lands, a
    verdict that never claims a grasp its estimate did not make, and the control loop at 50 Hz."""
    res = run_px4_mission(px4_sitl.url, target_pose=TARGET, speed=0.5, allow_arm=True, out=tmp_path / "f", say=_silent)
    f = read_flight(tmp_path / "f")
    meta = f.metadata
    assert "landed" in [e.name for e in f.events], [e.name for e in f.events]
    if res.success:
        assert meta["grasp"]["within_bounds"], meta["grasp"]
    else:
        assert res.reason.startswith(HONEST_FAILURES), res.reason
    assert meta["control_loop"]["rate_hz"] >= 49.0, meta["control_loop"]


# Mocap mode, as on the real drone: PX4's EKF2 fuses the pose a mocap bridge sends (here SIH's truth through
# fly/px4/sih_mocap.py, scripts/px4-sitl.sh start --mocap) instead of GPS + baro.
@pytest.mark.parametrize("speed", [0.5, 1.25, 2.0])
def test_grasp_mission_succeeds_against_px4_on_mocap(px4_sitl_mocap, speed, tmp_path):
    res = run_px4_mission(
        px4_sitl_mocap.url, target_pose=TARGET, speed=speed, allow_arm=True, out=tmp_path / "f", say=_silent
    )
    assert res.success, res.reason
    meta = read_flight(tmp_path / "f").metadata
    assert meta["control_loop"]["rate_hz"] >= 49.0, meta["control_loop"]
    assert meta["grasp"]["within_bounds"] and meta["grasp"]["judged_from"].startswith("vehicle estimate")


@pytest.mark.parametrize("motion", ["linear", "turntable"])
def test_moving_virtual_target_is_grasped_against_px4_on_mocap(px4_sitl_mocap, motion, tmp_path):
    res = run_px4_mission(
        px4_sitl_mocap.url,
        target_pose=TARGET,
        speed=0.5,
        allow_arm=True,
        out=tmp_path / "f",
        target_motion=motion,
        say=_silent,
    )
    assert res.success, res.reason
    assert read_flight(tmp_path / "f").metadata["target_motion"]["tracked"]


# The fault tests check PX4's failsafes and the mission's reaction, not tracking: their mission must stay in
# the air until the fault. On SIH's GPS/IMU estimate PX4 wanders 0.4 m RMS around its own setpoint
# (benchmarks/RESULTS.md), which trips the default settle and tracking limits first, so these flights use
# limits above that wander (the default limits' own tests are the mocap ones).
FAULT_CONFIG = """mission:
  approach:
    settle_tolerance_m: 0.8
    settle_speed_m_s: 0.8
    settle_timeout_s: 20.0
  safety:
    max_tracking_error_m: 1.5
"""


class MissionProcess:
    """`softdrone fly mission` against PX4 in its own process (so that it can be stalled), its output collected."""

    def __init__(self, tmp_path, *extra):
        cfg = tmp_path / "fault.yaml"
        cfg.write_text(FAULT_CONFIG)
        code = "import sys; from softdrone_cli.main import run_cli; sys.exit(run_cli(sys.argv[1:]))"
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-u",
                "-c",
                code,
                "fly",
                "mission",
                "--connect",
                "udpin:0.0.0.0:14540",
                "--target-source",
                "oracle",
                "--target-pose",
                ",".join(map(str, TARGET)),
                "--arm",
                "--config",
                str(cfg),
                "--out",
                str(tmp_path / "f"),
                *extra,
            ],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(
            target=lambda: self.lines.extend(iter(self.proc.stdout.readline, "")), daemon=True
        )
        self._reader.start()

    @property
    def output(self) -> str:
        return "".join(self.lines)

    def wait(self, timeout_s: float = 120.0) -> int:
        rc = self.proc.wait(timeout=timeout_s)
        self._reader.join(timeout=5)
        return rc

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGCONT)
            self.proc.kill()
            self.proc.wait()


def _wait_airborne(px4_sitl, mission: MissionProcess | None = None, timeout_s: float = 60.0) -> None:
    """Poll PX4's own land detector through its shell until it reports flying (fails with the mission's output)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if "landed: False" in px4_sitl.command("listener", "vehicle_land_detected", "-n", "1"):
            return
        if mission is not None and mission.proc.poll() is not None:
            pytest.fail(f"the mission ended before take-off:\n{mission.output}")
        time.sleep(0.5)
    pytest.fail("PX4 never took off" + (f":\n{mission.output}" if mission else ""))


def test_link_drop_px4_runs_its_own_failsafe(px4_sitl, tmp_path):
    mission = MissionProcess(tmp_path)
    try:
        _wait_airborne(px4_sitl, mission)
        time.sleep(3.0)
        px4_sitl.command("mavlink", "stop-all")  # the radio link dies: nothing in, nothing out
        rc = mission.wait()
    finally:
        mission.kill()
    out = mission.output
    assert rc == 1 and "link" in out, out
    # PX4 lost the offboard stream (COM_OF_LOSS_T) and, without RC, ran its own failsafe: with the defaults
    # that is RTL (it climbs to RTL_RETURN_ALT first, so it is still flying here); nothing of ours commanded it
    time.sleep(2.0)
    status = px4_sitl.command("listener", "vehicle_status", "-n", "1")
    assert "arming_state: 2" in status, status
    navs = _nav_states(px4_sitl.new_ulogs()[-1])
    after = navs[navs.index(NAV_OFFBOARD) + 1 :]
    assert after and after[0] in PX4_FAILSAFE_MODES and NAV_OFFBOARD not in after, navs


def test_offboard_loss_mission_stalled_px4_leaves_offboard_and_the_mission_stops(px4_sitl, tmp_path):
    mission = MissionProcess(tmp_path)
    try:
        _wait_airborne(px4_sitl, mission)
        time.sleep(3.0)
        mission.proc.send_signal(signal.SIGSTOP)  # the companion computer stalls: setpoints stop, heartbeats too
        time.sleep(2.5)  # > COM_OF_LOSS_T (1 s)
        mission.proc.send_signal(signal.SIGCONT)
        rc = mission.wait()
    finally:
        mission.kill()
    out = mission.output
    assert rc == 1, out
    assert any(w in out for w in ("OFFBOARD", "stale", "link", "failsafe")), out
    time.sleep(3.0)
    navs = _nav_states(px4_sitl.new_ulogs()[-1]) if px4_sitl.new_ulogs() else []
    assert NAV_OFFBOARD in navs and navs[navs.index(NAV_OFFBOARD) + 1] != NAV_OFFBOARD, navs


def test_pilot_mode_switch_hands_control_to_px4_without_a_commanded_landing(px4_sitl, tmp_path):
    result = {}
    cfg = tmp_path / "fault.yaml"
    cfg.write_text(FAULT_CONFIG)

    def fly():
        result["res"] = run_px4_mission(
            px4_sitl.url, target_pose=TARGET, speed=0.5, allow_arm=True, out=tmp_path / "f", config=cfg, say=_silent
        )

    th = threading.Thread(target=fly, daemon=True)
    th.start()
    _wait_airborne(px4_sitl)
    time.sleep(1.0)
    # what a pilot's (or GCS operator's) switch to Hold does; POSCTL itself needs RC, which SITL has not
    px4_sitl.command("commander", "mode", "auto:loiter")
    th.join(timeout=120)
    res = result["res"]
    assert not res.success, res.reason
    status = px4_sitl.command("listener", "vehicle_status", "-n", "1")
    assert "nav_state: 4" in status and "arming_state: 2" in status, status  # PX4 holds it, armed
    assert "landed: False" in px4_sitl.command("listener", "vehicle_land_detected", "-n", "1")
    time.sleep(2.0)
    navs = _nav_states(px4_sitl.new_ulogs()[-1])
    assert NAV_AUTO_LOITER in navs[navs.index(NAV_OFFBOARD) :] and NAV_AUTO_LAND not in navs, navs  # no landing of ours


def test_analyze_reads_the_ulog_px4_wrote(px4_sitl, tmp_path, cli):
    run_px4_mission(px4_sitl.url, target_pose=TARGET, speed=0.5, allow_arm=True, out=tmp_path / "f", say=_silent)
    time.sleep(2.0)
    px4_sitl_logs = px4_sitl.new_ulogs()
    assert px4_sitl_logs, "PX4 wrote no ULog"
    ulog = px4_sitl_logs[-1]
    # PX4's log holds no gripper command from a virtual gripper: the grasp time is given (10 s into the log)
    code, out, err = cli("analyze", "tracking", str(ulog), "--grasp-time", "10")
    assert code == 0, out + err
    assert "position error at grasp" in out, out
    # PX4's own log: its estimate against SIH's truth stays within what issue 17 measured (< 2 m)
    lp, gt = _ulog_topic(ulog, "vehicle_local_position"), _ulog_topic(ulog, "vehicle_local_position_groundtruth")
    e = np.hypot(
        lp["x"] - np.interp(lp["timestamp"], gt["timestamp"], gt["x"]),
        lp["y"] - np.interp(lp["timestamp"], gt["timestamp"], gt["y"]),
    )
    assert np.max(e) < 2.0
