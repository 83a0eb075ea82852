"""CLI commands: annotate_synth (thin: parse options, call the stage)."""

import pathlib
from typing import Optional

import typer

from .common import parse_list, parse_size, print_outputs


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
        coco: pathlib.Path = typer.Option(
            None, "--coco", help="Also write the ground truth as a COCO keypoint dataset here."
        ),
        occluder: bool = typer.Option(False, "--occluder", help="Place an occluder next to the target."),
        motion_blur: bool = typer.Option(False, "--motion-blur", help="Blur colour frames by the camera motion."),
        coco_only: bool = typer.Option(
            False,
            "--coco-only",
            help="Write only a COCO training dataset to OUT (no bag): --frames over --scenes re-randomised scenes.",
        ),
        scenes: int = typer.Option(10, "--scenes", help="With --coco-only: number of re-randomised scenes."),
        randomize: Optional[bool] = typer.Option(
            None,
            "--randomize/--no-randomize",
            help="With --coco-only: domain randomisation (backgrounds, lighting, distractors, occluders, noise, blur, JPEG, flight views; default on).",
        ),
        role: str = typer.Option(
            "train",
            "--role",
            help="With --coco-only: train, or test (a held-out set: seeds and backgrounds never used by train).",
        ),
        distance: Optional[str] = typer.Option(
            None, "--distance", help="With --coco-only: camera distance range MIN,MAX in m (randomised: 0.5,3)."
        ),
        overwrite: bool = typer.Option(False, "--overwrite", help="Replace existing outputs."),
    ) -> None:
        """Render a hand-held RGB-D sweep of a checkerboard and a target into a rosbag with ground truth.

        With --coco-only: a (domain-randomised) COCO training dataset instead, e.g.
        softdrone annotate synth data/medkit_test --coco-only --frames 200 --scenes 20 --role test

        Example: softdrone annotate synth synth_out --object medkit --board 8x13 --square 0.04 --frames 60 --seed 0
        """
        from annotate.board import parse_board
        from annotate.synth import render_coco_dataset, run_synth
        from softdrone_core.errors import AnnotateInputError

        if not coco_only and (randomize or role != "train" or distance):
            raise AnnotateInputError("--randomize, --role and --distance apply to --coco-only datasets")
        if coco_only:
            from annotate.domain_randomization import DomainRandomization

            try:
                rng_d = tuple(float(v) for v in parse_list(distance)) if distance else None
            except ValueError:
                rng_d = ()
            if rng_d is not None and len(rng_d) != 2:
                raise AnnotateInputError(f"--distance: expected MIN,MAX in m, got '{distance}'")
            dr = None
            if randomize is not False:
                try:
                    dr = DomainRandomization(**({"distance_m": rng_d} if rng_d else {}))
                except ValueError as exc:
                    raise AnnotateInputError(f"--distance: {exc}") from None
            ds = render_coco_dataset(
                out,
                object_name=object_name,
                frames=frames,
                scenes=scenes,
                seed=seed,
                size=parse_size(size, "--size"),
                overwrite=overwrite,
                randomize=dr,
                role=role,
                **({"distance_m": rng_d} if rng_d and dr is None else {}),
            )
            print_outputs(f"rendered {frames} frames ({role}{', domain-randomised' if dr else ''})", {"coco": ds})
            return

        res = run_synth(
            out,
            object_name=object_name,
            board=parse_board(board),
            square_m=square,
            frames=frames,
            seed=seed,
            fmt=fmt,
            size=parse_size(size, "--size"),
            compressed=compressed,
            coco_dir=coco,
            occluder=occluder,
            overwrite=overwrite,
            motion_blur=motion_blur,
        )
        paths = {"bag": res.bag, "ground truth": res.sidecar}
        if res.coco is not None:
            paths["coco"] = res.coco
        print_outputs(f"rendered {res.frames} frames", paths)

    @app.command("merge")
    def merge(
        out: pathlib.Path = typer.Argument(..., help="Output folder of the merged COCO dataset."),
        datasets: list[pathlib.Path] = typer.Argument(..., help="Two or more single-object COCO dataset folders."),
        overwrite: bool = typer.Option(False, "--overwrite", help="Replace OUT if it exists."),
    ) -> None:
        """Merge single-object COCO datasets into one, for one network over several objects.

        Keypoints are named OBJECT/KEYPOINT; an image labels only its own object's keypoints. The flight
        stage picks the flown object's channels by name.

        Example: softdrone annotate merge data/all data/medkit data/box data/bottle
        """
        from annotate.merge import merge_datasets

        ds = merge_datasets(out, list(datasets), overwrite=overwrite)
        print_outputs(f"merged {len(datasets)} datasets", {"coco": ds})
