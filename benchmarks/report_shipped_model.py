"""Markdown tables of a shipped detector's held-out evaluation (its eval.json), for benchmarks/RESULTS.md.

    .venv/bin/python benchmarks/report_shipped_model.py sample_data/models/medkit_box_bottle

Per object: median / mean error, detection rate and PCK@5px at the 912x256 scale, COCO keypoint AP, confusions
(other objects' channels firing), then the error by distance (the paper's Fig. 3D), and the compact model's
recorded accuracy cost against FP32. Reads only the files `make models` wrote.
"""

from __future__ import annotations

import argparse
import json
import pathlib


def _f(v, fmt="{:.1f}") -> str:
    return "-" if v is None else fmt.format(v)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model_dir", type=pathlib.Path)
    args = ap.parse_args()
    ev = json.loads((args.model_dir / "eval.json").read_text())
    meta = json.loads((args.model_dir / "model.json").read_text())
    onnx = args.model_dir / meta["files"]["onnx"]
    print(f"model: {args.model_dir} ({meta['object']}, {meta['precision']}, {onnx.stat().st_size / 1e6:.1f} MB, "
          f"input {meta['input_size'][0]}x{meta['input_size'][1]}, head {meta['upsample_channels']} ch)")  # fmt: skip
    print(f"held-out test set: {ev['images']} images, {ev['keypoints_labelled']} labelled keypoints\n")
    print("| object | images | median px | mean px | detection rate | PCK@5px | COCO AP | confusions |")
    print("|---|---|---|---|---|---|---|---|")
    rows = dict(ev.get("per_object") or {meta["object"]: ev})
    for name, m in rows.items():
        ap_ = (m.get("coco") or {}).get("AP")
        print(f"| {name} | {m['images']} | {_f(m['median_error_px'])} | {_f(m['mean_error_px'])} | "
              f"{_f(m['detection_rate'], '{:.3f}')} | {_f(m['pck'], '{:.3f}')} | {_f(ap_, '{:.3f}')} | "
              f"{m.get('confusions', '-')} |")  # fmt: skip
    print(f"| all | {ev['images']} | {_f(ev['median_error_px'])} | {_f(ev['mean_error_px'])} | "
          f"{_f(ev['detection_rate'], '{:.3f}')} | {_f(ev['pck'], '{:.3f}')} | "
          f"{_f((ev.get('coco') or {}).get('AP'), '{:.3f}')} | - |")  # fmt: skip
    base = ev.get("mean_keypoint_baseline") or {}
    print(f"\nMean-keypoint baseline (a network that learned nothing about the image): median "
          f"{_f(base.get('median_error_px'))} px.\n")  # fmt: skip
    print("Error by distance (median px at 912x256 / detection rate):\n")
    names = list(rows)
    print("| distance m | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    bins = sorted({(r["distance_min_m"], r["distance_max_m"]) for m in rows.values() for r in m.get("by_distance", [])})
    for lo, hi in bins:
        cells = []
        for name in names:
            r = next(
                (
                    r
                    for r in rows[name].get("by_distance", [])
                    if (r["distance_min_m"], r["distance_max_m"]) == (lo, hi)
                ),
                None,
            )
            cells.append(
                "-"
                if r is None
                else f"{_f(r['median_error_px'])} / {_f(r['detection_rate'], '{:.2f}')} ({r['images']})"
            )
        print(f"| {lo:g}-{hi:g} | " + " | ".join(cells) + " |")
    acc = ((ev.get("compact") or {}).get("accuracy")) or {}
    if acc:
        f, c = acc["fp32"], acc["compact"]
        print(f"\nCompact ({ev['compact']['precision']}) vs FP32 on {acc['images']} validation images: median "
              f"{_f(c['median_error_px'])} vs {_f(f['median_error_px'])} px ({100 * acc['median_error_rel']:+.1f} %), "
              f"detection {_f(c['detection_rate'], '{:.3f}')} vs {_f(f['detection_rate'], '{:.3f}')}, keypoints moved "
              f"{_f(acc['median_shift_vs_fp32_px'], '{:.2f}')} px median; bytes {ev['compact']['bytes']}")  # fmt: skip


if __name__ == "__main__":
    main()
