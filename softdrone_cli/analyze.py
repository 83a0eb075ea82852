"""`softdrone analyze`: Flight logs -> drift, tracking, pose errors, bounds, report."""

import typer

from . import analyze_cmds

app = typer.Typer(help="Flight logs -> drift, tracking, pose errors, bounds, report.", no_args_is_help=True)

for _module in (analyze_cmds,):
    _module.register(app)
