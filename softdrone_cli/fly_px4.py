"""CLI: `softdrone fly mission` (PX4 over MAVLink) and `softdrone fly sim-vehicle` (thin)."""

from __future__ import annotations

import pathlib
from typing import Optional

import typer

from .common import console, parse_floats


def register(app: typer.Typer) -> None:
    @app.command("sim-vehicle")
    def sim_vehicle(
        listen: str = typer.Option(
            "udpout:127.0.0.1:14540",
            "--listen",
            help="MAVLink endpoint (PX4 SITL convention: udpout to the companion's 14540).",
        ),
        duration: Optional[float] = typer.Option(
            None, "--duration", help="Stop after this many seconds (default: Ctrl+C)."
        ),
        offboard_loss: str = typer.Option("hold", "--offboard-loss", help="Action when setpoints stop: hold | land."),
        boot_delay: float = typer.Option(
            3.0, "--boot-delay", help="Seconds after start during which arming is refused."
        ),
        ekf_wander: str = typer.Option(
            "none", "--ekf-wander", help="Estimate error: none (exact) | sih (EKF2 on SIH's sensors, as in PX4 SITL)."
        ),
        seed: int = typer.Option(0, "--seed", help="Seed of the estimate noise and wander."),
        system_id: int = typer.Option(1, "--system-id", help="Its MAVLink system id (PX4 MAV_SYS_ID)."),
        link_drop_at: Optional[float] = typer.Option(
            None, "--link-drop-at", help="Fault: the radio link dies this many s after take-off."
        ),
        link_drop_for: Optional[float] = typer.Option(
            None, "--link-drop-for", help="... and comes back after this many s (default: never)."
        ),
        pilot_switch_at: Optional[float] = typer.Option(
            None, "--pilot-switch-at", help="Fault: the pilot switches to POSCTL this many s after take-off."
        ),
        gps_loss_at: Optional[float] = typer.Option(
            None, "--gps-loss-at", help="Fault: the position estimate is lost (PX4 lands) at this time."
        ),
        stall_at: Optional[float] = typer.Option(None, "--stall-at", help="Fault: telemetry stalls at this time ..."),
        stall_for: float = typer.Option(2.0, "--stall-for", help="... for this many s."),
        offboard_deny: int = typer.Option(0, "--offboard-deny", help="Fault: deny the first N OFFBOARD requests."),
        origin_offset: Optional[str] = typer.Option(
            None, "--origin-offset", help="PX4's local origin shifted by X,Y,Z (m, ENU) from take-off."
        ),
    ) -> None:
        """Run the flight-core simulator behind a MAVLink endpoint that behaves like PX4.

        Fault options rehearse failsafes; their times are seconds after the first take-off.

        Example: softdrone fly sim-vehicle --listen udpout:127.0.0.1:14540 --link-drop-at 8
        """
        from fly.app.sim_endpoint import serve_sim_vehicle
        from fly.px4.sim_faults import SimFaultPlan

        offset = tuple(parse_floats(origin_offset, 3, "--origin-offset")) if origin_offset else (0.0, 0.0, 0.0)
        faults = SimFaultPlan(
            link_drop_at_s=link_drop_at,
            link_drop_for_s=float("inf") if link_drop_for is None else link_drop_for,
            pilot_switch_at_s=pilot_switch_at,
            gps_loss_at_s=gps_loss_at,
            stall_at_s=stall_at,
            stall_for_s=stall_for,
            offboard_deny=offboard_deny,
            origin_offset_m=offset,
        )
        serve_sim_vehicle(
            listen,
            duration_s=duration,
            offboard_loss_action=offboard_loss,
            boot_arm_delay_s=boot_delay,
            say=lambda s: console.print(s, highlight=False),
            ekf_wander=ekf_wander,
            seed=seed,
            faults=faults,
            system_id=system_id,
        )

    @app.command("mission")
    def mission(
        connect: str = typer.Option(
            ..., "--connect", help="udpin:0.0.0.0:14540 | serial:/dev/ttyTHS0:921600 | tcp:HOST:PORT"
        ),
        object_name: str = typer.Option("medkit", "--object", help="Target object model."),
        speed: float = typer.Option(0.5, "--speed", help="Grasp speed (m/s); the paper flew 0.5-3."),
        target_source: str = typer.Option("oracle", "--target-source", help="model | oracle | mocap"),
        target_pose: Optional[str] = typer.Option(
            None, "--target-pose", help="Virtual target X,Y,Z,YAW (world ENU from take-off; m, rad)."
        ),
        model: Optional[pathlib.Path] = typer.Option(
            None, "--model", help="model.json of `softdrone train export` (default: the shipped one of the object)."
        ),
        gripper: str = typer.Option("sim", "--gripper", help="sim | serial:PORT[:BAUD] | gpio[:CHIP:B1:B0]"),
        gripper_states: Optional[pathlib.Path] = typer.Option(
            None, "--gripper-states", help="Winch angles per state (default: the shipped file)."
        ),
        external_pose: str = typer.Option(
            "none",
            "--external-pose",
            help="Forward a pose to PX4: none | replay:BAG#TOPIC[:vio|mocap] "
            "(VIO as ODOMETRY, mocap as ATT_POS_MOCAP).",
        ),
        camera: str = typer.Option(
            "none", "--camera", help="none | realsense | replay:BAG (for --target-source model)"
        ),
        target_motion: str = typer.Option(
            "static", "--target-motion", help="Move the oracle / mocap virtual target: static | linear | turntable."
        ),
        target_speed: Optional[float] = typer.Option(
            None, "--target-speed", help="Linear walker / turntable speed (m/s; default 0.15 / 0.08)."
        ),
        track_target: bool = typer.Option(
            False, "--track-target", help="Keep estimating the target through the approach (a moving target)."
        ),
        arm: bool = typer.Option(
            False,
            "--arm",
            help="Allow arming the vehicle (required for every MAVLink vehicle, fly sim-vehicle included).",
        ),
        config: Optional[pathlib.Path] = typer.Option(
            None, "--config", help="Flight config YAML (mission:, px4:, perception:, camera:, gripper: sections)."
        ),
        sets: Optional[list[str]] = typer.Option(
            None,
            "--set",
            help="Override a config field: SECTION.KEY=VALUE (repeatable), e.g. perception.smoother.lag_s=2.",
        ),
        seed: int = typer.Option(0, "--seed", help="Seed of the observation point and the oracle's noise."),
        out: pathlib.Path = typer.Option(pathlib.Path("flight"), "--out", help="Flight log folder."),
        overwrite: bool = typer.Option(False, "--overwrite", help="Replace an existing --out."),
        system_id: Optional[int] = typer.Option(
            None, "--system-id", help="Fly the autopilot with this MAVLink system id (default: the first heard)."
        ),
    ) -> None:
        """Fly a grasp mission on PX4 over MAVLink (real vehicle or SITL); prints `success`, `failure: <reason>`
        or, without a target truth, `flown: <estimated errors>` (exit 1 on failure).

        Without a real target, --target-source oracle --target-pose X,Y,Z,YAW places a virtual one that
        the oracle observes from the vehicle's reported pose through the camera model.

        Example: softdrone fly mission --connect udpin:0.0.0.0:14540 --target-source oracle --target-pose 2.5,0,0.75,0 --arm --out flight1
        """
        from fly.app.config import parse_sets
        from fly.app.px4_flight import run_px4_mission

        pose = parse_floats(target_pose, 4, "--target-pose") if target_pose else None
        res = run_px4_mission(
            connect,
            object_name=object_name,
            speed=speed,
            target_source=target_source,
            target_pose=pose,
            model=model,
            gripper=gripper,
            camera=camera,
            allow_arm=arm,
            config=config,
            seed=seed,
            out=out,
            overwrite=overwrite,
            gripper_states=gripper_states,
            external_pose=external_pose,
            target_motion=target_motion,
            target_speed=target_speed,
            track_target=track_target,
            system_id=system_id,
            sets=parse_sets(sets),
            say=lambda s: console.print(s, highlight=False),
        )
        # success | failure: REASON | flown: the estimated errors (no target truth: nothing proves a grasp)
        console.print(res.outcome + (f": {res.reason}" if res.reason else ""), highlight=False)
        console.print(f"flight log: {res.log_dir}")
        if res.outcome == "failure":
            raise typer.Exit(1)
