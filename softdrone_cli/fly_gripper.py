"""CLI commands: fly_gripper (thin: parse options, call the stage)."""

import typer


def register(app: typer.Typer) -> None:
    """Add this module's commands to the group."""
