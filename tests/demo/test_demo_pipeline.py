"""`softdrone demo` end to end on a short sweep: every stage runs and its outputs are where it says."""

from __future__ import annotations

import json

import pytest

from softdrone_core.errors import InputError
from softdrone_demo.pipeline import _remove_old_demo, _spread


@pytest.mark.slow
def test_demo_runs_every_stage_and_reports_its_outputs(cli, tmp_path):
    out = tmp_path / "demo"
    code, stdout, err = cli("demo", "--out", str(out), "--frames", "30", "--train-minutes", "0.1")
    assert code == 0, stdout + err
    summary = json.loads((out / "summary.json").read_text())
    assert [s["name"] for s in summary["steps"]] == [
        "render a sample scene",
        "label 3 frames",
        "annotate (board poses -> COCO)",
        "train + export the detector",
        "simulated grasp mission",
        "analyze the flight",
    ]
    for step in summary["steps"]:
        for path in step["outputs"].values():
            assert (tmp_path / path).exists() or __import__("pathlib").Path(path).exists(), path
    assert summary["outcome"] == "success"
    # the annotation against the renderer's truth: a sanity bound on this short 30-frame sweep (the issue's
    # acceptance, median <= 1 px and p95 <= 2.5 px, is tested on its own in tests/annotate)
    err_px = summary["annotation_error_vs_truth"]
    assert err_px["median_px"] <= 1.0 and err_px["p95_px"] <= 4.0
    assert "report.md" in stdout and "summary.json" in stdout
    # an existing output is never replaced without --overwrite
    code, stdout, err = cli("demo", "--out", str(out))
    assert code == 2 and "--overwrite" in (stdout + err)


def test_overwrite_never_deletes_a_folder_that_is_not_a_demo_output(tmp_path):
    precious = tmp_path / "thesis"
    precious.mkdir()
    (precious / "chapter1.tex").write_text("...")
    with pytest.raises(InputError, match="not an earlier demo output"):
        _remove_old_demo(precious)
    assert (precious / "chapter1.tex").exists()


def test_labelled_frames_are_spread_over_the_sweep():
    assert _spread(80, 3) == [20, 40, 59]
    assert len(set(_spread(30, 3))) == 3


def test_undefined_detector_errors_are_left_out_not_printed_as_nan():
    from softdrone_demo.pipeline import _metrics

    nothing_detected = {
        "median_error_px": float("nan"),
        "mean_error_px": float("nan"),
        "detection_rate": 0.0,
        "pck": 0.0,
        "images": 12,
    }
    assert _metrics(nothing_detected) == {"detection_rate": 0.0, "pck": 0.0}


@pytest.mark.slow
def test_the_demo_fine_tunes_the_shipped_detector_and_flies_it_only_when_it_is_good_enough(
    cli, tmp_path, shipped_models
):
    out = tmp_path / "demo"
    code, stdout, err = cli("demo", "--out", str(out), "--frames", "30", "--train-minutes", "0.2")
    assert code == 0, stdout + err
    s = json.loads((out / "summary.json").read_text())
    assert s["shipped_model"] and "medkit" in json.loads(open(s["shipped_model"]).read())["object"]
    before, after = s["fine_tune"]["before"], s["fine_tune"]["after"]
    assert after["val_detection_rate"] >= 0.9  # the "it must detect"
    assert {"val_median_px", "val_detection_rate"} <= set(before) & set(after)  # before/after are reported
    m = s["detector_metrics"]
    good = m.get("median_error_px", 1e9) <= 8.0 and m["detection_rate"] >= 0.9
    assert s["flight_keypoints"] == "model"  # the demo's grasp flies a learned detector, asserted from summary.json
    assert s["flight_detector"] == ("fine-tuned" if good else "shipped")
    assert s["flight_keypoint_error"]["frames"] > 10 and "fine-tuned the shipped detector" in stdout
