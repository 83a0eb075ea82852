"""The ``softdrone`` command line (Typer). Thin: parse options, call a stage, print."""
