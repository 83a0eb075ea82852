"""CLI commands: fly_perceive (thin: parse options, call the stage)."""

import pathlib
from typing import Optional

import typer

from .common import console, print_outputs


def register(app: typer.Typer) -> None:
    """Add this module's commands to the group."""

    @app.command("perceive")
    def perceive(
        bag: pathlib.Path = typer.Argument(..., help="Bag with colour, aligned depth, CameraInfo (and odometry)."),
        out: pathlib.Path = typer.Option(
            None, "--out", help="Output folder (default: <bag>_perceive next to the bag)."
        ),
        object_name: str = typer.Option("medkit", "--object", help="Target: medkit, box, bottle or an object YAML."),
        model: pathlib.Path = typer.Option(
            None,
            "--model",
            help="Exported keypoint model (model.json or its run dir; default: the shipped one of the object).",
        ),
        oracle: pathlib.Path = typer.Option(
            None, "--oracle", help="Use oracle keypoints from this ground-truth sidecar (truth.json)."
        ),
        truth: pathlib.Path = typer.Option(
            None, "--truth", help="Ground-truth sidecar for error reporting with --model."
        ),
        truth_topic: str = typer.Option(
            None,
            "--truth-topic",
            help="Report errors against this motion-capture pose topic of the "
            "target (same world frame as the camera poses).",
        ),
        pixel_noise: float = typer.Option(1.0, "--pixel-noise", help="Oracle: keypoint pixel noise (px, 1 sigma)."),
        dropout: float = typer.Option(0.0, "--dropout", help="Oracle: probability a keypoint is missed."),
        outlier_rate: float = typer.Option(
            0.0, "--outlier-rate", help="Oracle: probability a detection is an outlier."
        ),
        seed: int = typer.Option(0, "--seed", help="Oracle: random seed."),
        pose_topic: str = typer.Option(None, "--pose-topic", help="Odometry or camera-pose topic (default: guessed)."),
        pose_time_offset: float = typer.Option(
            0.0, "--pose-time-offset", help="Seconds added to the pose and truth stamps (camera clock - pose clock)."
        ),
        color_topic: str = typer.Option(None, "--color-topic", help="Colour topic (default: guessed)."),
        depth_topic: str = typer.Option(None, "--depth-topic", help="Aligned depth topic (default: guessed)."),
        overlay_every: int = typer.Option(1, "--overlay-every", help="Write every n-th overlay PNG (0: none)."),
        max_frames: int = typer.Option(None, "--max-frames", help="Stop after this many colour frames."),
        backend: str = typer.Option("onnxruntime", "--backend", help="Model runtime: onnxruntime or torch."),
        sets: Optional[list[str]] = typer.Option(
            None,
            "--set",
            help="Override a perception setting: perception.KEY=VALUE (repeatable), e.g. perception.smoother.lag_s=2.",
        ),
        flight_log: bool = typer.Option(
            True, "--flight-log/--no-flight-log", help="Also write OUT/flight (MCAP flight log)."
        ),
        overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing output folder."),
    ) -> None:
        """Replay a bag through keypoints -> TLS registration -> fixed-lag smoother; estimates CSV, overlays, errors.

        Example: softdrone fly perceive synth_out/medkit.bag --object medkit --oracle synth_out/truth.json --out perceive_out
        """
        from fly.app.config import perception_from_sets
        from fly.app.perceive import PerceiveOptions, run_perceive
        from fly.perception.keypoint_sources import OracleConfig
        from softdrone_core.config import from_dict

        perception = perception_from_sets(sets)
        oracle_cfg = from_dict(
            {"pixel_sigma_px": pixel_noise, "dropout_prob": dropout, "outlier_prob": outlier_rate, "seed": seed},
            OracleConfig,
            source="--pixel-noise/--dropout/--outlier-rate",
        )
        opts = PerceiveOptions(
            color_topic=color_topic,
            depth_topic=depth_topic,
            pose_topic=pose_topic,
            overlay_every=overlay_every,
            max_frames=max_frames,
            oracle=oracle_cfg,
            backend=perception.detector.backend if any("detector.backend" in s for s in sets or ()) else backend,
            estimator=perception.estimator(),
            min_confidence=perception.detector.min_confidence,
            flight_log=flight_log,
            truth_topic=truth_topic,
            pose_time_offset_s=pose_time_offset,
        )
        out_dir = out if out is not None else bag.parent / f"{bag.stem}_perceive"
        res = run_perceive(
            bag, out_dir, object_name, model=model, oracle=oracle, truth=truth, options=opts, overwrite=overwrite
        )
        console.print(f"{res.frames} frames, {res.measured} measured, processing rate {res.rate_hz:.1f} Hz")
        if res.errors:
            console.print("distance (m)   frames  meas t (cm)  meas r (deg)  est t (cm)  est r (deg)")
            for r in res.errors:

                def f(v, scale=1.0):
                    return "      -" if v is None else f"{v * scale:7.2f}"

                lo, hi = r["distance_m"]
                console.print(
                    f"{lo:4.2f}-{hi:4.2f}     {r['frames']:6d}  {f(r['meas_t_err_m'], 100)}      "
                    f"{f(r['meas_r_err_deg'])}       {f(r['est_t_err_m'], 100)}     {f(r['est_r_err_deg'])}"
                )
        paths = {"estimates": res.estimates_csv, "summary": res.summary_json}
        if res.overlays is not None:
            paths["overlays"] = res.overlays
        if res.flight_log is not None:
            paths["flight log"] = res.flight_log
        print_outputs("perceive", paths)
