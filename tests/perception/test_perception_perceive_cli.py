"""`softdrone fly perceive`: replay a rendered bag with oracle keypoints; outputs, errors vs distance, bad input."""

import csv
import json

import numpy as np
import pytest

from fly.perception.replay import PoseTrack, load_ground_truth
from softdrone_core.errors import FlightInputError
from softdrone_core.flightlog import read_flight
from softdrone_core.transforms import SE3


@pytest.fixture(scope="module")
def synth(tmp_path_factory):
    from annotate.synth import run_synth

    return run_synth(tmp_path_factory.mktemp("synth") / "out", frames=8, size=(424, 240), seed=3, clutter=2)


def test_perceive_with_oracle_writes_estimates_overlays_and_errors(cli, synth, tmp_path):
    out = tmp_path / "perc"
    code, stdout, err = cli(
        "fly",
        "perceive",
        synth.bag,
        "--object",
        "medkit",
        "--oracle",
        synth.sidecar,
        "--out",
        out,
        "--overlay-every",
        "2",
    )
    assert code == 0, err
    assert "processing rate" in stdout and "distance (m)" in stdout
    rows = list(csv.DictReader(open(out / "estimates.csv")))
    assert len(rows) == 8
    assert sum(r["status"] in ("ok", "reset") for r in rows) >= 6
    assert len(list((out / "overlays").glob("*.png"))) == 4
    summary = json.loads((out / "summary.json").read_text())
    assert summary["topics"]["pose"] == "/synth/camera_pose" and summary["processing_rate_hz"] > 0
    errs = list(csv.DictReader(open(out / "errors.csv")))
    meas = [float(r["meas_t_err_m"]) for r in errs if r["meas_t_err_m"]]
    assert np.median(meas) < 0.02
    assert summary["errors_vs_distance"] and all(b["frames"] > 0 for b in summary["errors_vs_distance"])
    flight = read_flight(out / "flight")
    # an estimate in every frame from the first registered one (the oracle's stated error widens the bounds, and
    # then a pose needs half the keypoints: this bag's first frame has 4 of 10 within them and is refused)
    first = next(i for i, r in enumerate(rows) if r["status"] in ("ok", "reset"))
    assert first <= 1 and all(r["status"] in ("ok", "reset", "gated") for r in rows[first:])
    assert len(flight.target_estimate.t_s) == 8 - first and len(flight.target_ground_truth.t_s) == 8
    assert len(flight.target_measurements.t_s) == sum(bool(r["meas_x"]) for r in rows)


def test_perceive_refuses_to_overwrite(cli, synth, tmp_path):
    out = tmp_path / "perc"
    out.mkdir()
    code, _, err = cli("fly", "perceive", synth.bag, "--oracle", synth.sidecar, "--out", out)
    assert code == 2 and "exists" in err


def test_perceive_needs_a_model_or_the_oracle(cli, synth, tmp_path):
    code, _, err = cli("fly", "perceive", synth.bag, "--out", tmp_path / "p")
    assert code == 2 and "--model" in err and "--oracle" in err


def test_perceive_rejects_a_sidecar_for_another_object(cli, synth, tmp_path):
    code, _, err = cli(
        "fly", "perceive", synth.bag, "--object", "box", "--oracle", synth.sidecar, "--out", tmp_path / "p"
    )
    assert code == 2 and "medkit" in err


def test_perceive_reports_a_missing_bag(cli, tmp_path):
    code, _, err = cli(
        "fly", "perceive", tmp_path / "nope.bag", "--oracle", tmp_path / "t.json", "--out", tmp_path / "p"
    )
    assert code == 2 and "not found" in err


def test_ground_truth_rejects_other_json(tmp_path):
    p = tmp_path / "truth.json"
    p.write_text(json.dumps({"schema": "other"}))
    with pytest.raises(FlightInputError, match="softdrone.synth/1"):
        load_ground_truth(p)


def test_pose_track_interpolates_and_refuses_gaps():
    track = PoseTrack(
        np.array([0, 10, 1_000_000_000]),
        [SE3.identity(), SE3.from_yaw(0.2, [1.0, 0, 0]), SE3.identity()],
        "/odom",
        "body",
    )
    mid = track.at(5)
    assert np.allclose(mid.t, [0.5, 0, 0]) and mid.yaw() == pytest.approx(0.1)
    assert track.at(500_000_000) is None and track.at(-1) is None and track.at(10) is not None


def _rewrite_bag(src_bag, dst_bag, drop=None, shift_s=None):
    """A copy of ``src_bag`` without ``drop[topic]`` (message indices: a mocap dropout) and with the header stamps
    of ``shift_s[topic]`` moved by that many seconds (another clock)."""
    from rosbags.highlevel import AnyReader

    from softdrone_core.bag_write import BagWriter

    drop, shift_s = drop or {}, shift_s or {}
    seen: dict[str, int] = {}
    with AnyReader([src_bag]) as reader, BagWriter(dst_bag, "ros1") as w:
        for conn, t_ns, raw in reader.messages():
            k = seen[conn.topic] = seen.get(conn.topic, -1) + 1
            if k in drop.get(conn.topic, ()):
                continue
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic in shift_s:
                ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec + int(shift_s[conn.topic] * 1e9)
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            w.write_msg(conn.topic, conn.msgtype, msg, t_ns)


def test_errors_against_the_targets_motion_capture_topic_match_the_sidecars(cli, synth, tmp_path):
    def errors(*args):
        out = tmp_path / f"p{len(list(tmp_path.iterdir()))}"
        code, _, err = cli(
            "fly",
            "perceive",
            *args,
            "--object",
            "medkit",
            "--oracle",
            synth.sidecar,
            "--overlay-every",
            "0",
            "--out",
            out,
        )
        assert code == 0, err
        return list(csv.DictReader(open(out / "errors.csv"))), json.loads((out / "summary.json").read_text())

    by_sidecar, _ = errors(synth.bag)
    by_topic, summary = errors(synth.bag, "--truth-topic", "/synth/target_pose")
    assert summary["truth"] == {
        "source": "topic",
        "topic": "/synth/target_pose",
        "sidecar": None,
        "frames_without_truth": 0,
    }
    assert len(by_topic) == len(by_sidecar) == 8
    for a, b in zip(by_sidecar, by_topic):
        for key in ("distance_m", "meas_t_err_m", "est_t_err_m", "est_r_err_deg"):
            assert (a[key] == b[key] == "") or float(a[key]) == pytest.approx(float(b[key]), abs=1e-4), key

    # frames 3-5 of the target's motion capture are missing: those frames get no error, not an interpolated one
    gappy = tmp_path / "gappy.bag"
    _rewrite_bag(synth.bag, gappy, drop={"/synth/target_pose": range(2, 6)})
    rows, summary = errors(gappy, "--truth-topic", "/synth/target_pose")
    assert summary["truth"]["frames_without_truth"] == 4 and len(rows) == 4


def test_truth_topic_bad_input_is_one_clear_error(cli, synth, tmp_path):
    code, _, err = cli(
        "fly", "perceive", synth.bag, "--oracle", synth.sidecar, "--truth-topic", "/mocap/nope", "--out", tmp_path / "a"
    )
    assert code == 2 and "/mocap/nope" in err and "/synth/target_pose" in err
    code, _, err = cli(
        "fly",
        "perceive",
        synth.bag,
        "--oracle",
        synth.sidecar,
        "--truth",
        synth.sidecar,
        "--truth-topic",
        "/synth/target_pose",
        "--out",
        tmp_path / "b",
    )
    assert code == 2 and "one ground truth" in err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_a_pose_clock_offset_is_named_with_the_fix_and_the_fix_restores_the_errors(cli, synth, tmp_path):
    # the camera-pose and mocap topics on a clock 5 s ahead of the camera's (e.g. recorded on another computer)
    shifted = tmp_path / "shifted.bag"
    _rewrite_bag(synth.bag, shifted, shift_s={"/synth/camera_pose": 5.0, "/synth/target_pose": 5.0})
    args = (
        "--object",
        "medkit",
        "--oracle",
        synth.sidecar,
        "--truth-topic",
        "/synth/target_pose",
        "--overlay-every",
        "0",
    )
    code, _, err = cli("fly", "perceive", shifted, *args, "--out", tmp_path / "bad")
    assert code == 2 and "covers none of the 8 colour frames" in err and "-5.000 s" in err
    assert "--pose-time-offset" in err and not (tmp_path / "bad").exists()
    code, _, err = cli("fly", "perceive", shifted, *args, "--pose-time-offset", "-5", "--out", tmp_path / "ok")
    assert code == 0, err
    code, _, err = cli("fly", "perceive", synth.bag, *args, "--out", tmp_path / "ref")
    assert code == 0, err
    fixed = list(csv.DictReader(open(tmp_path / "ok" / "errors.csv")))
    ref = list(csv.DictReader(open(tmp_path / "ref" / "errors.csv")))
    assert len(fixed) == len(ref) == 8
    assert [r["est_t_err_m"] for r in fixed] == [r["est_t_err_m"] for r in ref]
