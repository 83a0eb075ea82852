"""Regenerate docs/label_page.png: the labelling page on the shipped sample bag, driven by headless Chromium.

    .venv/bin/python scripts/label_screenshot.py [--out docs/label_page.png]

Clicks the true keypoint pixels (from the bag's truth.json) in two frames, then shows a third
frame with two keypoints placed and the live estimate (rings) of the others.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import shutil
import tempfile

from annotate.board import Board
from annotate.label import prepare_session
from annotate.label_server import LabelServer
from softdrone_core.paths import sample_data_dir


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="docs/label_page.png")
    a = ap.parse_args()
    from playwright.sync_api import sync_playwright

    bag_dir = sample_data_dir() / "bags" / "medkit_640x360"
    truth = json.loads((bag_dir / "truth.json").read_text())
    tmp = pathlib.Path(tempfile.mkdtemp())
    session = prepare_session(bag_dir / "medkit.bag", "medkit", tmp / "labels.json", Board(8, 13, 0.04), auto=3)
    srv = LabelServer(session).start()
    names = truth["keypoint_names"]
    by_index = {f["index"]: f for f in truth["frames"]}
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=shutil.which("chromium"), args=["--no-sandbox"])
            page = browser.new_context(viewport={"width": 1280, "height": 640}, bypass_csp=True).new_page()
            page.goto(srv.url)
            page.wait_for_function("window.softdrone && window.softdrone.ready")
            for i, fr in enumerate(session.frames):
                t = by_index[fr.frame]
                todo = [(n, uv, v) for n, uv, v in zip(names, t["keypoints_uv_px"], t["visibility"])]
                if i == len(session.frames) - 1:
                    todo = todo[:2]
                for n, uv, v in todo:
                    page.evaluate(f"window.softdrone.state.selected = {json.dumps(n)}")
                    if v != 2 or uv is None:
                        page.keyboard.press("s")
                        continue
                    x, y = page.evaluate(f"window.softdrone.imageToScreen({uv[0]}, {uv[1]})")
                    box = page.locator("#canvas").bounding_box()
                    page.mouse.click(box["x"] + x, box["y"] + y)
                if i < len(session.frames) - 1:
                    page.keyboard.press("n")
                    continue
                # zoom in around the object for the picture
                pts = [uv for uv in t["keypoints_uv_px"] if uv is not None]
                cu, cv = sum(q[0] for q in pts) / len(pts), sum(q[1] for q in pts) / len(pts)
                x, y = page.evaluate(f"window.softdrone.imageToScreen({cu}, {cv})")
                box = page.locator("#canvas").bounding_box()
                page.mouse.move(box["x"] + x, box["y"] + y)
                for _ in range(3):
                    page.mouse.wheel(0, -250)
                    page.wait_for_timeout(50)
            page.wait_for_timeout(800)
            out = pathlib.Path(a.out)
            out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(out))
            browser.close()
    finally:
        srv.stop()
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
