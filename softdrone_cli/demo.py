"""`softdrone demo`: the whole chain on built-in sample data."""

import pathlib

import typer


def register(app: typer.Typer) -> None:
    @app.command("demo")
    def demo(
        out: pathlib.Path = typer.Option(pathlib.Path("demo_out"), "--out", help="Output folder."),
        overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing output folder."),
        seed: int = typer.Option(0, "--seed", help="Random seed."),
    ) -> None:
        """Run the whole chain on built-in sample data and print where the outputs are.

        Example: softdrone demo --out demo_out
        """
        from demo_pipeline import run_demo  # noqa: F401  (placeholder until wired)
