"""`softdrone annotate`: Rosbags with a checkerboard -> COCO keypoint dataset (inspect, calibrate, label, run, synth, merge)."""

import typer

from . import annotate_label, annotate_run, annotate_synth

app = typer.Typer(
    help="Rosbags with a checkerboard -> COCO keypoint dataset (inspect, calibrate, label, run, synth, merge).",
    no_args_is_help=True,
)

for _module in (
    annotate_synth,
    annotate_run,
    annotate_label,
):
    _module.register(app)
