"""CLI commands: fly sim, fly campaign (thin: parse options, call the stage)."""

import pathlib
from typing import Optional

import typer

from .common import console, parse_floats, parse_list, print_outputs


def register(app: typer.Typer) -> None:
    """Add this module's commands to the group."""

    @app.command("sim")
    def sim(
        out: pathlib.Path = typer.Option(..., "--out", help="Flight log folder to write (MCAP bag + flight.yaml)."),
        object_name: str = typer.Option(
            None, "--object", help="Target: medkit, box, bottle or an object YAML (default: medkit)."
        ),
        speed: float = typer.Option(None, "--speed", help="Grasp speed along the grasp axis (m/s; default 0.5)."),
        mode: str = typer.Option(None, "--mode", help="vision (VIO + camera + perception; default) or mocap."),
        target: str = typer.Option(None, "--target", help="Target motion: static (default), linear or turntable."),
        target_speed: float = typer.Option(None, "--target-speed", help="Linear walker / turntable speed (m/s)."),
        keypoints: str = typer.Option(
            None,
            "--keypoints",
            help="model, oracle (the ablation) or auto (default: the shipped detector in vision mode, else oracle).",
        ),
        model: pathlib.Path = typer.Option(
            None,
            "--model",
            help="Exported keypoint model (model.json or its run dir; default: the shipped one of the object).",
        ),
        render: bool = typer.Option(None, "--render/--no-render", help="Render camera images (default: with --model)."),
        config: pathlib.Path = typer.Option(
            None,
            "--config",
            help="Flight config YAML (flight:, mission:, perception:, sim:, camera:, "
            "gripper: sections), or a flight's flight.yaml to fly it again.",
        ),
        sets: Optional[list[str]] = typer.Option(
            None,
            "--set",
            help="Override a config field: SECTION.KEY=VALUE (repeatable), e.g. perception.smoother.lag_s=2.",
        ),
        gripper_states: pathlib.Path = typer.Option(
            None, "--gripper-states", help="Winch angles per state (from `fly gripper optimize`)."
        ),
        seed: int = typer.Option(
            None, "--seed", help="Random seed of the scene, noise and observation point (default 0)."
        ),
        paced: bool = typer.Option(False, "--paced", help="Run at wall-clock pace (default: lockstep, faster)."),
        overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing flight folder."),
    ) -> None:
        """Fly one simulated grasp mission; prints `success` or `failure: <reason>` (exit 1 on failure).

        Options left out come from --config (a flight.yaml flies that flight again), else the defaults.

        Example: softdrone fly sim --object medkit --speed 0.5 --mode vision --out flights/medkit_0.5
        """
        from fly.app.campaign import run_sim
        from fly.app.config import parse_sets

        kp = keypoints or ("model" if model is not None else None)  # None: from --config, else oracle
        res = run_sim(
            object_name=object_name,
            speed=speed,
            mode=mode,
            target=target,
            keypoints=kp,
            model=model,
            seed=seed,
            out=out,
            overwrite=overwrite,
            render=render,
            config=config,
            paced=paced,
            target_speed=target_speed,
            gripper_states=gripper_states,
            sets=parse_sets(sets),
        )
        console.print("success" if res.success else f"failure: {res.reason}", markup=False, highlight=False)
        print_outputs("flight log", {"folder": res.log_dir})
        if not res.success:
            raise typer.Exit(1)

    @app.command("campaign")
    def campaign(
        out: pathlib.Path = typer.Option(..., "--out", help="Campaign folder (flights/, table.md, summary.csv)."),
        objects: str = typer.Option(
            None, "--objects", help="Comma-separated objects (default: the scenario's, else medkit,box,bottle)."
        ),
        speeds: str = typer.Option(
            None,
            "--speeds",
            help="Comma-separated grasp speeds (m/s), relative to a moving "
            "target (default: the scenario's, else 0.5,1.25,2,3).",
        ),
        trials: int = typer.Option(None, "--trials", help="Seeded trials per cell (default: the scenario's, else 10)."),
        mode: str = typer.Option(None, "--mode", help="vision or mocap (default: the scenario's, else vision)."),
        target: str = typer.Option(
            None, "--target", help="static, linear or turntable (default: the scenario's, else static)."
        ),
        target_speed: str = typer.Option(
            None, "--target-speed", help="Moving target speed(s), comma-separated (m/s): one table row each."
        ),
        scenario: str = typer.Option(
            None,
            "--scenario",
            help="A preset (walker, walker-slow, walker-fast, "
            "turntable: the paper's moving-target experiments) or "
            "a scenario YAML file.",
        ),
        sweep: str = typer.Option(
            None,
            "--sweep",
            help="Sweep one config key: SECTION.KEY=V1,V2,... (any key --set reaches), one table row per value.",
        ),
        keypoints: str = typer.Option(
            None,
            "--keypoints",
            help="model, oracle (the ablation) or auto (default: the shipped detector in vision mode).",
        ),
        model: pathlib.Path = typer.Option(
            None, "--model", help="Exported keypoint model (default: the shipped one of the object)."
        ),
        jobs: int = typer.Option(1, "--jobs", help="Flights in parallel (processes; with --ray local: its CPUs)."),
        ray: str = typer.Option(
            None,
            "--ray",
            help="Fly the trials as Ray tasks (pip install 'softdrone[cluster]'): "
            "local (a Ray instance on this machine), auto, HOST:PORT or "
            "ray://HOST:10001 (a cluster).",
        ),
        seed: int = typer.Option(0, "--seed", help="Seed of the first trial (trial k uses seed + k)."),
        config: pathlib.Path = typer.Option(None, "--config", help="Flight config YAML, for every flight."),
        sets: Optional[list[str]] = typer.Option(
            None, "--set", help="Override a config field: SECTION.KEY=VALUE (repeatable), for every flight."
        ),
        gripper_states: pathlib.Path = typer.Option(
            None, "--gripper-states", help="Winch angles per state (from `fly gripper optimize`)."
        ),
        overwrite: bool = typer.Option(False, "--overwrite", help="Start over when the folder holds another campaign."),
    ) -> None:
        """Fly objects x setups x speeds x trials simulated missions (resumable); prints the success table.

        Example: softdrone fly campaign --objects medkit,box,bottle --speeds 0.5,1.25,2,3 --trials 10 --mode vision --jobs 2 --out campaign

        Example: softdrone fly campaign --scenario walker --trials 10 --ray local --out walker

        Example: softdrone fly campaign --objects box --speeds 0.5 --sweep sim.estimate.vio_bias_sigma_per_speed=0.005,0.0134,0.03 --out sweep
        """
        from fly.app.campaign import run_campaign
        from fly.app.config import parse_sets

        kp = keypoints or ("model" if model is not None else "auto")
        res = run_campaign(
            parse_list(objects) if objects else None,
            parse_floats(speeds, what="--speeds") if speeds else None,
            trials=trials,
            mode=mode,
            target=target,
            keypoints=kp,
            model=model,
            jobs=jobs,
            out=out,
            seed=seed,
            overwrite=overwrite,
            config=config,
            gripper_states=gripper_states,
            sets=parse_sets(sets),
            target_speeds=parse_floats(target_speed, what="--target-speed") if target_speed else None,
            scenario=scenario,
            sweep=sweep,
            ray=ray,
        )
        console.print(res.table_md, markup=False, highlight=False)
        console.print(f"{res.flown_now} flights flown now, {res.skipped} already there", markup=False)
        if res.errors:
            console.print(
                f"{len(res.errors)} flights left no folder (run the same command again to fly them): "
                + "; ".join(f"{pathlib.Path(p).name}: {r}" for p, r in list(res.errors.items())[:3]),
                markup=False,
                highlight=False,
            )
        print_outputs(
            "campaign", {"table": out / "table.md", "summary": out / "summary.csv", "flights": out / "flights"}
        )
