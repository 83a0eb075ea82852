"""A minimal PX4 ULog writer for tests (format spec: docs.px4.io "ULog File Format").

No real ``.ulg`` could be obtained offline, so the tests write ULogs in both PX4 field
layouts with this module and read them back with pyulog (the reader under test).
"""

from __future__ import annotations

import struct

import numpy as np

MAGIC = b"ULog\x01\x12\x35"
_FMT = {"uint64_t": "Q", "int64_t": "q", "float": "f", "double": "d", "uint8_t": "B", "int8_t": "b",
        "uint16_t": "H", "int16_t": "h", "uint32_t": "I", "int32_t": "i", "bool": "?"}


def _msg(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


def _parse(field: str) -> tuple[str, int, str]:
    typ, name = field.split(" ")
    n = 1
    if "[" in typ:
        typ, n_text = typ[:-1].split("[")
        n = int(n_text)
    return typ, n, name


def write_ulog(path, topics: dict[str, tuple[list[str], np.ndarray]], info: dict[str, str] | None = None,
               start_us: int = 1_000_000) -> None:
    """``topics``: name -> (fields like ``"uint64_t timestamp"``, ``"float[3] position"``; rows (N, n_values))."""
    out = bytearray(MAGIC + b"\x01" + struct.pack("<Q", start_us))
    out += _msg(b"B", bytes(16) + struct.pack("<3Q", 0, 0, 0))
    for key, value in (info or {}).items():
        k = f"char[{len(value)}] {key}".encode()
        out += _msg(b"I", struct.pack("<B", len(k)) + k + value.encode())
    packers = {}
    for name, (fields, _rows) in topics.items():
        out += _msg(b"F", f"{name}:{''.join(f + ';' for f in fields)}".encode())
        packers[name] = "<" + "".join(_FMT[t] * n for t, n, _ in map(_parse, fields))
    for msg_id, name in enumerate(topics):
        out += _msg(b"A", struct.pack("<BH", 0, msg_id) + name.encode())
    stream = []
    for msg_id, (name, (_fields, rows)) in enumerate(topics.items()):
        for row in np.asarray(rows, dtype=float):
            stream.append((int(row[0]), msg_id, name, row))
    for t_us, msg_id, name, row in sorted(stream, key=lambda s: (s[0], s[1])):
        vals = [int(row[0])] + [float(x) for x in row[1:]]
        fmt = packers[name]
        vals = [int(v) if c in "QqBbHhIi" else (bool(v) if c == "?" else v) for v, c in zip(vals, fmt[1:])]
        out += _msg(b"D", struct.pack("<H", msg_id) + struct.pack(fmt, *vals))
    with open(path, "wb") as fh:
        fh.write(bytes(out))


# field layouts of the topics the reader uses
LOCAL_POSITION = ["uint64_t timestamp", "float x", "float y", "float z", "float vx", "float vy", "float vz",
                  "float heading"]  # unchanged across versions
ATTITUDE = ["uint64_t timestamp", "float[4] q"]
ODOMETRY_PRE_114 = ["uint64_t timestamp", "float x", "float y", "float z", "float[4] q", "float vx", "float vy",
                    "float vz", "uint8_t local_frame"]
ODOMETRY_114 = ["uint64_t timestamp", "uint64_t timestamp_sample", "float[3] position", "float[4] q",
                "float[3] velocity", "uint8_t pose_frame", "uint8_t velocity_frame"]
TRAJ_SETPOINT_PRE_114 = ["uint64_t timestamp", "float x", "float y", "float z", "float yaw", "float vx", "float vy",
                         "float vz"]
TRAJ_SETPOINT_114 = ["uint64_t timestamp", "float[3] position", "float[3] velocity", "float[3] acceleration",
                     "float yaw"]
LOCAL_POSITION_SETPOINT = ["uint64_t timestamp", "float x", "float y", "float z", "float yaw", "float vx", "float vy",
                           "float vz"]


def synthetic_px4_flight(path, layout: str = "1.14", with_setpoints: bool = True, n: int = 400, rate_hz: float = 50.0,
                         tracking_ned_m=(0.02, -0.01, 0.03)) -> dict:
    """A circle flown in NED at 2 m altitude; returns the truth in NED (t_s, p_ned, v_ned, yaw_ned, q_ned_frd)."""
    t = np.arange(n) / rate_hz
    w = 0.5
    p = np.column_stack([3 * np.cos(w * t), 3 * np.sin(w * t), np.full(n, -2.0)])
    v = np.column_stack([-3 * w * np.sin(w * t), 3 * w * np.cos(w * t), np.zeros(n)])
    yaw = np.arctan2(v[:, 1], v[:, 0])
    q = np.column_stack([np.cos(yaw / 2), np.zeros(n), np.zeros(n), np.sin(yaw / 2)])
    t_us = (1_000_000 + t * 1e6).astype(np.int64)
    sp = p - np.asarray(tracking_ned_m)
    topics = {"vehicle_local_position": (LOCAL_POSITION, np.column_stack([t_us, p, v, yaw])),
              "vehicle_attitude": (ATTITUDE, np.column_stack([t_us, q]))}
    if layout == "1.14":
        # odometry: NED velocity, sampled 5 ms before publishing; visual odometry: body-frame (FRD) velocity
        v_body = np.column_stack([np.hypot(v[:, 0], v[:, 1]), np.zeros(n), v[:, 2]])  # heading = direction of flight
        topics["vehicle_odometry"] = (ODOMETRY_114, np.column_stack([t_us + 5000, t_us, p, q, v, np.ones(n),
                                                                     np.ones(n)]))
        topics["vehicle_visual_odometry"] = (ODOMETRY_114, np.column_stack([t_us, t_us, p + 0.05, q, v_body,
                                                                            np.ones(n), np.full(n, 3)]))
        if with_setpoints:
            topics["trajectory_setpoint"] = (TRAJ_SETPOINT_114, np.column_stack([t_us, sp, v, np.zeros((n, 3)), yaw]))
    else:
        topics["vehicle_odometry"] = (ODOMETRY_PRE_114, np.column_stack([t_us, p, q, v, np.zeros(n)]))
        topics["vehicle_visual_odometry"] = (ODOMETRY_PRE_114, np.column_stack([t_us, p + 0.05, q, v, np.zeros(n)]))
        if with_setpoints:
            topics["vehicle_local_position_setpoint"] = (LOCAL_POSITION_SETPOINT, np.column_stack([t_us, sp, yaw, v]))
    write_ulog(path, topics, {"sys_name": "PX4", "ver_sw_release": "0x010e0000" if layout == "1.14" else "0x010c0000"})
    return {"t_s": t, "p_ned": p, "v_ned": v, "yaw_ned": yaw, "q_ned_frd": q, "sp_ned": sp}
