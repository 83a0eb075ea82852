"""CLI commands: annotate_synth (thin: parse options, call the stage)."""

import pathlib

import typer

from .common import parse_size, print_outputs


def register(app: typer.Typer) -> None:
    """Add this module's commands to the group."""

    @app.command("synth")
    def synth(
        out: pathlib.Path = typer.Argument(..., help="Output folder (bag + truth.json)."),
        object_name: str = typer.Option("medkit", "--object", help="Target: medkit, box, bottle or an object YAML."),
        board: str = typer.Option("8x13", "--board", help="Checkerboard inner corners COLSxROWS."),
        square: float = typer.Option(0.04, "--square", help="Checkerboard square size (m)."),
        frames: int = typer.Option(60, "--frames", help="Number of frames to render."),
        seed: int = typer.Option(0, "--seed", help="Random seed (scene, sweep, noise)."),
        fmt: str = typer.Option("ros1", "--format", help="Bag format: ros1 (.bag), sqlite3 or mcap (ROS 2)."),
        size: str = typer.Option("1280x720", "--size", help="Image size WIDTHxHEIGHT (D455 intrinsics scaled)."),
        compressed: bool = typer.Option(False, "--compressed", help="JPEG colour and compressedDepth PNG depth."),
        coco: pathlib.Path = typer.Option(None, "--coco", help="Also write the ground truth as a COCO keypoint dataset here."),
        occluder: bool = typer.Option(False, "--occluder", help="Place an occluder next to the target."),
        motion_blur: bool = typer.Option(False, "--motion-blur", help="Blur colour frames by the camera motion."),
        overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing outputs."),
    ) -> None:
        """Render a hand-held RGB-D sweep of a checkerboard and a target into a rosbag with ground truth.

        Example: softdrone annotate synth synth_out --object medkit --board 8x13 --square 0.04 --frames 60 --seed 0
        """
        from annotate.board import parse_board
        from annotate.synth import run_synth

        res = run_synth(out, object_name=object_name, board=parse_board(board), square_m=square, frames=frames,
                        seed=seed, fmt=fmt, size=parse_size(size, "--size"), compressed=compressed, coco_dir=coco,
                        occluder=occluder, overwrite=overwrite, motion_blur=motion_blur)
        paths = {"bag": res.bag, "ground truth": res.sidecar}
        if res.coco is not None:
            paths["coco"] = res.coco
        print_outputs(f"rendered {res.frames} frames", paths)
