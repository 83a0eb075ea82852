"""Simulated grasp flights and campaigns of them (the paper's success-vs-speed experiments).

* :func:`run_sim` flies one seeded mission in the simulator and writes its flight
  log (``<out>/bag`` + ``flight.yaml``); returns a :class:`MissionOutcome`.
* :func:`run_campaign` flies objects x setups x speeds x trials in parallel processes
  (``jobs``) or as Ray tasks (``ray``, :mod:`fly.app.campaign_ray`), one flight folder per trial
  under ``<out>/flights/``, skips flights already there (resumable: a flight folder appears only
  when complete), and writes the success table in the paper's layout (``table.md``,
  ``summary.csv``, ``campaign.yaml``). A setup (:class:`Arm`) is a target motion and speed
  (``target_speeds``, a scenario's static reference: :mod:`fly.app.scenarios`) and a value of
  the swept config key (``sweep``, a sensitivity study); with several, each gets its table row
  and its tag in the flight folder names (``medkit_0.10mps_linear0.3_trial00``).

Success = the mission ran to its landing without an abort *and* the grasp model
(:mod:`fly.grasp_model`) says the object was inside the gripper's bounds at
closure and the drone stayed airborne afterwards.
"""

from __future__ import annotations

import csv
import io
import os
import pathlib
import re
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from multiprocessing import get_context
from typing import Any

import yaml

from softdrone_core.errors import FlightInputError, InputError
from softdrone_core.flight_metadata import read_flight_metadata
from softdrone_core.flightlog import is_flight_dir
from softdrone_core.io import atomic_write_text, check_output
from softdrone_core.lifeline import tied_to_parent
from softdrone_core.progress import track

from ..sim.targets import default_target_speed
from .config import KeypointKind, Mode, TargetKind, load_flight_config, shipped_model
from .outcome import MissionOutcome

MODES = ("vision", "mocap")
TARGETS = ("static", "linear", "turntable")
KEYPOINTS = ("auto", "oracle", "model")
CAMPAIGN_FILE = "campaign.yaml"
CAMPAIGN_SCHEMA = "softdrone.campaign/1"
DEFAULT_OBJECTS = ("medkit", "box", "bottle")  # paper: the static experiments' objects
DEFAULT_SPEEDS_M_S = (0.5, 1.25, 2.0, 3.0)  # paper: the grasp speeds of its static experiments


def _check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise FlightInputError(f"{name}: unknown '{value}'; choose one of {', '.join(choices)}")


def run_sim(
    object_name: str | None = None,
    speed: float | None = None,
    mode: Mode | None = None,
    target: TargetKind | None = None,
    keypoints: KeypointKind | None = None,
    model: str | pathlib.Path | None = None,
    seed: int | None = None,
    out: str | pathlib.Path = "flight",
    overwrite: bool = False,
    render: bool | None = None,
    config: str | pathlib.Path | None = None,
    faults: dict | None = None,
    paced: bool = False,
    target_speed: float | None = None,
    render_threads: int = 0,
    gripper_states: str | pathlib.Path | None = None,
    sets: dict | None = None,
) -> MissionOutcome:
    """Fly one simulated grasp mission and write its flight log to ``out``.

    Every flight option left None comes from ``config`` (a :class:`fly.app.config.FlightConfig` YAML, or a
    flight's ``flight.yaml``: the same flight again), else the defaults (medkit, 0.5 m/s, vision, static,
    oracle, seed 0). ``sets``: ``--set`` overrides (``{"perception.smoother.lag_s": 2}``), applied last.

    ``mode``: ``mocap`` (motion-capture vehicle and target estimates) or ``vision``
    (VIO drift, the D455 in the loop, perception estimates the target).
    ``keypoints``: ``oracle`` (projected CAD keypoints with detector noise; no
    rendering needed) or ``model`` (the trained detector on rendered images;
    needs ``model``). ``render``: draw camera images (default: only for the
    model). ``faults``: fault injection for tests (see
    :class:`fly.sim_vehicle.SimFaults`). ``paced``: keep to wall-clock time (default:
    lockstep, as fast as the CPU allows). ``target_speed``: of the linear walker
    (default 0.15 m/s; the paper also flew 0.3) or the turntable's tangential speed
    (default 0.08 m/s). ``render_threads``: Open3D ray-casting and detector threads (0: all cores;
    parallel campaigns use 1 per flight).
    """
    from .sim_flight import fly_simulated

    for name, value, choices in (
        ("mode", mode, MODES),
        ("target", target, TARGETS),
        ("keypoints", keypoints, KEYPOINTS),
    ):
        if value is not None:
            _check_choice(name, value, choices)
    if speed is not None and not (isinstance(speed, (int, float)) and 0.0 < float(speed) <= 4.0):
        raise FlightInputError(f"speed: expected a grasp speed in (0, 4] m/s, got {speed}")
    if target_speed is not None and not (0.0 <= float(target_speed) <= 1.0):
        raise FlightInputError(f"target speed: expected 0-1 m/s, got {target_speed}")
    out = pathlib.Path(out)
    check_output(out, overwrite)
    cfg = load_flight_config(
        config,
        sets,
        object=object_name,
        speed_m_s=None if speed is None else float(speed),
        mode=mode,
        target=target,
        keypoints=keypoints,
        model=model,
        seed=None if seed is None else int(seed),
        render=render,
        target_speed_m_s=None if target_speed is None else float(target_speed),
        faults=faults,
    )
    if gripper_states is not None:
        cfg = replace(cfg, gripper=replace(cfg.gripper, states=pathlib.Path(gripper_states)))
    if cfg.flight.target_speed_m_s is None and default_target_speed(cfg.flight.target) is not None:
        # resolved, so that the flight records its target's speed (analyze tells slow and fast walkers apart)
        cfg = replace(cfg, flight=replace(cfg.flight, target_speed_m_s=default_target_speed(cfg.flight.target)))
    f = cfg.flight
    if not 0.0 < f.speed_m_s <= 4.0:
        raise FlightInputError(f"speed: expected a grasp speed in (0, 4] m/s, got {f.speed_m_s}")
    if f.keypoints == "model" and f.model is None:
        raise FlightInputError(
            f"keypoints 'model': no shipped model (sample_data/models) covers '{f.object}'; give --model "
            "(a model.json or run dir from `softdrone train export`)"
        )
    if f.keypoints == "model" and f.mode != "vision":
        raise FlightInputError("keypoints 'model' is only used in vision mode")
    if f.render is None:  # resolved, so that the recorded config flies the same again
        cfg = replace(cfg, flight=replace(f, render=f.keypoints == "model"))
    return fly_simulated(cfg, out, overwrite, paced=bool(paced), render_threads=int(render_threads))


# ---------------------------------------------------------------------------
# campaigns
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Arm:
    """One setup of a campaign (one row per object in its table): the target's motion and speed, and the value
    of the swept config key. ``tag`` goes into the flight folder names ("" when the campaign has one setup)."""

    target: str = "static"
    target_speed_m_s: float | None = None
    sweep_key: str | None = None
    sweep_value: Any = None
    tag: str = ""

    @property
    def label(self) -> str:
        parts = [self.target if self.target_speed_m_s is None else f"{self.target} {self.target_speed_m_s:g} m/s"]
        if self.sweep_key is not None:
            parts.append(f"{self.sweep_key}={value_text(self.sweep_value)}")
        return ", ".join(parts)

    def sets(self) -> dict:
        return {self.sweep_key: self.sweep_value} if self.sweep_key is not None else {}

    def as_dict(self) -> dict:
        return {
            "tag": self.tag,
            "label": self.label,
            "target": self.target,
            "target_speed_m_s": self.target_speed_m_s,
            **({"sweep_key": self.sweep_key, "sweep_value": self.sweep_value} if self.sweep_key else {}),
        }


def value_text(v: Any) -> str:
    """A config value as the table and the folder names show it (numbers as %g, lists comma-joined)."""
    if isinstance(v, bool) or v is None:
        return str(v).lower()
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(value_text(x) for x in v) + "]"
    return str(v)


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", text).strip("_") or "_"


@dataclass(frozen=True)
class CampaignSpec:
    objects: tuple[str, ...]
    speeds_m_s: tuple[float, ...]
    trials: int
    mode: str = "vision"
    target: str = "static"
    keypoints: str = "oracle"
    model: str | None = None
    seed: int = 0
    config: str | None = None  # mission:/sim: overrides flown in every trial
    gripper_states: str | None = None  # winch angles per state (None: the shipped, FEM-optimised file)
    sets: dict | None = None  # --set overrides of the flight config, for every flight
    target_speeds_m_s: tuple[float, ...] = ()  # one setup per speed of the moving target (): its default)
    static_reference: bool = False  # also the static target at the same grasp speeds (the table's reference)
    scenario: str | None = None  # the scenario's name (a preset or a file's), for the title and the record
    sweep_key: str | None = None  # the swept config key (--sweep KEY=V1,V2,...): one setup per value
    sweep_values: tuple = ()

    def arms(self) -> list[Arm]:
        """The setups, in table order: the static reference first, then each target speed, each x the sweep."""
        targets: list[tuple[str, float | None]] = []
        if self.static_reference and self.target != "static":
            targets.append(("static", None))
        targets += [(self.target, v) for v in (self.target_speeds_m_s or (None,))]
        sweeps: list[tuple[str | None, Any]] = (
            [(self.sweep_key, v) for v in self.sweep_values] if self.sweep_key else [(None, None)]
        )
        many = len(targets) * len(sweeps) > 1
        arms = []
        for t, v in targets:
            for k, x in sweeps:
                tag = []
                if many and len(targets) > 1:
                    tag.append(t if v is None else f"{t}{v:g}")
                if many and k is not None:
                    tag.append(f"{k.rsplit('.', 1)[-1]}={_safe(value_text(x))}")
                arms.append(Arm(t, v, k, x, "_".join(tag)))
        return arms

    def flights(self) -> list[tuple[str, float, int, str, Arm]]:
        """(object, speed, seed, folder name, setup) of every flight, in table order. Trial k of every object, speed
        and setup uses seed + k: a paired design (the same scenes and noise draws)."""
        return [
            (o, s, self.seed + k, flight_name(o, s, k, a.tag), a)
            for o in self.objects
            for a in self.arms()
            for s in self.speeds_m_s
            for k in range(self.trials)
        ]

    def as_dict(self) -> dict:
        arms = self.arms()
        return {
            "schema": CAMPAIGN_SCHEMA,
            "objects": list(self.objects),
            "speeds_m_s": list(self.speeds_m_s),
            "trials": self.trials,
            "mode": self.mode,
            "target": self.target,
            "keypoints": self.keypoints,
            "model": self.model,
            "seed": self.seed,
            # only when given, so that campaigns from before these options still resume; with a content
            # hash, so that resuming after the file changed is refused (the table would mix two setups)
            **{
                k: {"path": v, "sha256": _file_sha256(v)}
                for k, v in (("config", self.config), ("gripper_states", self.gripper_states))
                if v
            },
            **({"sets": dict(self.sets)} if self.sets else {}),
            **({"target_speeds_m_s": list(self.target_speeds_m_s)} if self.target_speeds_m_s else {}),
            **({"static_reference": True} if self.static_reference else {}),
            **({"scenario": self.scenario} if self.scenario else {}),
            **({"sweep": {"key": self.sweep_key, "values": list(self.sweep_values)}} if self.sweep_key else {}),
            # the setups and their folder-name tags (analyze's completeness reads them)
            **({"arms": [a.as_dict() for a in arms]} if len(arms) > 1 else {}),
        }


def _file_sha256(path: str) -> str:
    import hashlib

    return hashlib.sha256(pathlib.Path(path).read_bytes()).hexdigest()


@dataclass(frozen=True)
class CampaignResult:
    out: pathlib.Path
    table_md: str
    # (object, speed) -> (successes, flown); (object, speed, setup label) when the campaign has several setups
    successes: dict[tuple, tuple[int, int]]
    reasons: dict[str, int] = field(default_factory=dict)  # failure reason (first clause) -> count
    flown_now: int = 0
    skipped: int = 0
    errors: dict[str, str] = field(default_factory=dict)  # flights of this run that left no folder -> why


def flight_name(object_name: str, speed: float, trial: int, tag: str = "") -> str:
    """Folder name of one flight (an object given as a YAML path is named by its file stem; ``tag``: its setup,
    in a campaign of several)."""
    return f"{pathlib.Path(object_name).stem}_{speed:.2f}mps_{tag + '_' if tag else ''}trial{trial:02d}"


def _worker_init() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ["SOFTDRONE_PROGRESS"] = "0"


def _fly_trial(args: tuple) -> tuple[str, bool, str]:
    spec_d, obj, speed, seed, path, threads, arm_d = args
    try:
        res = run_sim(
            object_name=obj,
            speed=speed,
            mode=spec_d["mode"],
            target=arm_d["target"],
            keypoints=spec_d["keypoints"],
            model=spec_d["model"],
            seed=seed,
            out=path,
            overwrite=True,
            render_threads=threads,
            config=(spec_d.get("config") or {}).get("path"),
            gripper_states=(spec_d.get("gripper_states") or {}).get("path"),
            target_speed=arm_d["target_speed_m_s"],
            sets={**(spec_d.get("sets") or {}), **arm_d["sets"]},
        )
        return path, res.success, res.reason
    except Exception as exc:  # noqa: BLE001 - one broken flight must not stop the campaign; it is reported
        return path, False, f"error: {type(exc).__name__}: {exc}"


FLIGHT_KEYS_OF_THE_CAMPAIGN = {
    "flight.object": "--objects",
    "flight.speed_m_s": "--speeds",
    "flight.seed": "--seed",
    "flight.mode": "--mode",
    "flight.target": "--target",
    "flight.keypoints": "--keypoints",
    "flight.model": "--model",
}


def parse_sweep(text: str) -> tuple[str, tuple]:
    """``"sim.estimate.vio_bias_sigma_m_s=0.001,0.002"`` -> (key, values parsed as YAML). Commas inside brackets
    belong to a value (``sim.wind.gust_sigma_m_s=[0.4,0.4,0.2],[0.8,0.8,0.4]``)."""
    key, eq, rest = str(text).partition("=")
    key = key.strip()
    if not eq or not key or not rest.strip():
        raise FlightInputError(
            f"--sweep: expected SECTION.KEY=V1,V2,... (e.g. sim.estimate.vio_bias_sigma_m_s=0.001,0.002), got '{text}'"
        )
    items, depth, cur = [], 0, ""
    for ch in rest:
        depth += {"[": 1, "{": 1, "]": -1, "}": -1}.get(ch, 0)
        if ch == "," and depth == 0:
            items.append(cur)
            cur = ""
        else:
            cur += ch
    items.append(cur)
    values = []
    for item in items:
        if not item.strip():
            raise FlightInputError(f"--sweep {key}: an empty value in '{rest}'")
        try:
            values.append(yaml.safe_load(item))
        except yaml.YAMLError:
            raise FlightInputError(f"--sweep {key}: value '{item}' is not valid YAML") from None
    if len({repr(v) for v in values}) != len(values):
        raise FlightInputError(f"--sweep {key}: a value is given twice in '{rest}'")
    return key, tuple(values)


def config_keys() -> list[str]:
    """Every leaf key of the flight config that ``--set`` / ``--sweep`` reach (``sim.estimate.vio_latency_s``...)."""
    import dataclasses
    import typing

    from .config import FlightConfig

    def walk(cls, prefix: str) -> list[str]:
        hints = typing.get_type_hints(cls)
        out = []
        for f in dataclasses.fields(cls):
            tp = hints[f.name]
            key = f"{prefix}.{f.name}" if prefix else f.name
            out += walk(tp, key) if isinstance(tp, type) and dataclasses.is_dataclass(tp) else [key]
        return out

    return walk(FlightConfig, "")


def check_sweep_key(key: str, sets: dict | None, target_speeds: tuple) -> None:
    """A sweep key must be a leaf of the flight config, not one the campaign sets itself; else one line listing
    the known keys (those under the longest part of the key that exists)."""
    if key in FLIGHT_KEYS_OF_THE_CAMPAIGN:
        raise FlightInputError(f"--sweep {key}: the campaign sets it (use {FLIGHT_KEYS_OF_THE_CAMPAIGN[key]})")
    if key == "flight.target_speed_m_s" and target_speeds:
        raise FlightInputError(f"--sweep {key}: give the target speeds either with --target-speed or with --sweep")
    if sets and key in sets:
        raise FlightInputError(f"--sweep {key}: also given with --set; keep one")
    keys = config_keys()
    if key in keys:
        return
    parts = key.split(".")
    under = []
    for n in range(len(parts) - 1, 0, -1):
        prefix = ".".join(parts[:n]) + "."
        under = [k for k in keys if k.startswith(prefix)]
        if under:
            break
    shown = under or keys
    where = f" under '{prefix[:-1]}'" if under else ""
    raise FlightInputError(f"--sweep {key}: unknown config key; known keys{where}: {', '.join(shown)}")


def run_campaign(
    objects=None,
    speeds=None,
    trials: int | None = None,
    mode: str | None = None,
    target: str | None = None,
    keypoints: str = "auto",
    model: str | pathlib.Path | None = None,
    jobs: int = 1,
    out: str | pathlib.Path = "campaign",
    seed: int = 0,
    overwrite: bool = False,
    config: str | pathlib.Path | None = None,
    gripper_states: str | pathlib.Path | None = None,
    sets: dict | None = None,
    target_speeds=None,
    scenario: str | pathlib.Path | None = None,
    sweep: str | tuple | None = None,
    ray: str | None = None,
) -> CampaignResult:
    """Fly ``trials`` seeded missions for every object, speed and setup (``jobs`` processes, or Ray tasks).

    ``config``, ``gripper_states`` and ``sets`` are as for :func:`run_sim` and apply to every flight.
    ``target_speeds``: speeds of the moving target, one setup (table row) each. ``scenario``: a preset name or a
    scenario file (:mod:`fly.app.scenarios`) giving objects, speeds, mode, target, target speeds, the static
    reference and trials; the arguments given here win over it. ``sweep``: ``"KEY=V1,V2,..."`` (or (key, values)),
    one setup per value of one flight-config key (a sensitivity study). ``ray``: run the flights as Ray tasks
    (:mod:`fly.app.campaign_ray`): ``"local"`` starts a local Ray instance (or uses the one this process has),
    else a cluster address (``auto``, ``HOST:PORT``, ``ray://HOST:10001``).

    Resumable: an existing ``out`` made with the same parameters is continued
    (flights already there are kept); different parameters need ``overwrite``.
    """
    from softdrone_core.objects import load_object

    from .scenarios import load_scenario

    sc = load_scenario(scenario) if scenario is not None else None
    objects = tuple(objects) if objects is not None else (sc.objects if sc else DEFAULT_OBJECTS)
    speeds = tuple(float(s) for s in speeds) if speeds is not None else (sc.speeds_m_s if sc else DEFAULT_SPEEDS_M_S)
    trials = int(trials) if trials is not None else (sc.trials if sc and sc.trials else 10)
    mode = mode or (sc.mode if sc else "vision")
    target = target or (sc.target if sc else "static")
    target_speeds = (
        tuple(float(v) for v in target_speeds)
        if target_speeds
        else (tuple(sc.target_speeds_m_s) if sc and target == sc.target else ())
    )
    sets = {**(sc.sets if sc else {}), **(sets or {})}
    _check_choice("mode", mode, MODES)
    _check_choice("target", target, TARGETS)
    _check_choice("keypoints", keypoints, KEYPOINTS)
    if not objects or not speeds:
        raise FlightInputError("campaign: give at least one object and one speed")
    if trials < 1 or jobs < 1:
        raise FlightInputError(f"campaign: trials and jobs must be >= 1 (got trials={trials}, jobs={jobs})")
    for o in objects:
        load_object(o)  # fail early on unknown objects
    for s in speeds:
        if not 0.0 < s <= 4.0:
            raise FlightInputError(f"campaign: speed {s} m/s outside (0, 4]")
    if target_speeds and target == "static":
        raise FlightInputError("--target-speed: needs a moving target (--target linear or turntable)")
    for v in target_speeds:
        if not 0.0 <= v <= 1.0:
            raise FlightInputError(f"--target-speed: expected 0-1 m/s, got {v}")
    if len(set(target_speeds)) != len(target_speeds):
        raise FlightInputError(f"--target-speed: a speed is given twice ({', '.join(map(str, target_speeds))})")
    if keypoints in ("auto", "model") and model is None:
        # the shipped detector where one covers every object (each flight records the model it flew)
        uncovered = [o for o in objects if shipped_model(o) is None] if mode == "vision" else list(objects)
        if keypoints == "model" and uncovered:
            raise FlightInputError(f"keypoints 'model': no shipped model covers {', '.join(uncovered)}; give --model")
        keypoints = "oracle" if uncovered else "model"
    elif keypoints == "auto":
        keypoints = "model" if mode == "vision" else "oracle"
    sweep_key, sweep_values = (parse_sweep(sweep) if isinstance(sweep, str) else sweep) if sweep else (None, ())
    if sweep_key is not None:
        check_sweep_key(sweep_key, sets, target_speeds)
    spec = CampaignSpec(
        objects,
        speeds,
        int(trials),
        mode,
        target,
        keypoints,
        str(model) if model else None,
        int(seed),
        str(pathlib.Path(config).resolve()) if config else None,
        str(pathlib.Path(gripper_states).resolve()) if gripper_states else None,
        dict(sets) or None,
        target_speeds,
        bool(sc.static_reference) if sc else False,
        sc.name if sc else None,
        sweep_key,
        tuple(sweep_values),
    )
    _check_flight_files(config, gripper_states, sets)
    for arm in spec.arms():  # every swept value checked against its field's type before anything flies
        if arm.sweep_key is not None:
            try:
                _check_flight_files(config, None, {**sets, **arm.sets()})
            except InputError as exc:
                raise FlightInputError(f"--sweep {arm.sweep_key}={value_text(arm.sweep_value)}: {exc}") from None
    ray_session = None
    if ray is not None:
        from .campaign_ray import RaySession

        ray_session = RaySession.connect(
            ray, jobs, files=[p for p in (spec.config, spec.gripper_states, spec.model) if p]
        )  # an unreachable cluster: before any folder
    out = pathlib.Path(out)
    try:
        _prepare_campaign_dir(out, spec, overwrite)
    except BaseException:
        if ray_session is not None:
            ray_session.close()  # a Ray instance started for this run ends with it
        raise

    todo, skipped = [], 0
    for obj, speed, s, name, arm in spec.flights():
        path = out / "flights" / name
        if is_flight_dir(path):
            skipped += 1
        else:
            arm_d = {"target": arm.target, "target_speed_m_s": arm.target_speed_m_s, "sets": arm.sets()}
            todo.append((spec.as_dict(), obj, speed, s, str(path), 1 if jobs > 1 or ray_session else 0, arm_d))
    errors: dict[str, str] = {}
    if ray_session is not None:
        with ray_session:
            for done, _, reason in track(ray_session.run(todo, _fly_trial, _worker_init), "flights", total=len(todo)):
                if reason.startswith("error:"):
                    errors[done] = reason
    elif jobs == 1 or len(todo) <= 1:
        for args in track(todo, "flights", total=len(todo)):
            done, _, reason = _fly_trial(args)
            if reason.startswith("error:"):
                errors[done] = reason
    else:
        with ProcessPoolExecutor(
            max_workers=jobs, mp_context=get_context("spawn"), **tied_to_parent(_worker_init)
        ) as pool:  # no orphans on kill -9
            futures = [pool.submit(_fly_trial, a) for a in todo]
            for fut in track(as_completed(futures), "flights", total=len(futures)):
                done, _, reason = fut.result()
                if reason.startswith("error:"):
                    errors[done] = reason
    result = summarise(out, spec, errors)
    return CampaignResult(result.out, result.table_md, result.successes, result.reasons, len(todo), skipped, errors)


def _check_flight_files(config, gripper_states, sets=None) -> None:
    """Read the config and gripper-state files once, up front: a bad one is one clear error, not a campaign
    of failed flights."""
    from ..gripper_states import load_gripper_states
    from .sim_flight import load_sim_file_config

    if config is not None or sets:
        load_sim_file_config(None if config is None else pathlib.Path(config), sets)
    if gripper_states is not None:
        load_gripper_states(pathlib.Path(gripper_states))


def _prepare_campaign_dir(out: pathlib.Path, spec: CampaignSpec, overwrite: bool) -> None:
    """Resume a campaign with the same parameters; anything else there needs ``overwrite``."""
    import shutil

    meta_path = out / CAMPAIGN_FILE
    if out.exists() and any(out.iterdir()):
        old = yaml.safe_load(meta_path.read_text(encoding="utf-8")) if meta_path.is_file() else None
        if old != yaml.safe_load(yaml.safe_dump(spec.as_dict(), sort_keys=False)):  # as read back (tuples: lists)
            if not overwrite:
                what = "a campaign with other parameters" if old is not None else "something that is not a campaign"
                raise FlightInputError(f"{out}: holds {what}; pass --overwrite to start over, or another --out")
            shutil.rmtree(out / "flights", ignore_errors=True)
    (out / "flights").mkdir(parents=True, exist_ok=True)
    atomic_write_text(meta_path, yaml.safe_dump(spec.as_dict(), sort_keys=False))


def summarise(out: pathlib.Path, spec: CampaignSpec, errors: dict[str, str] | None = None) -> CampaignResult:
    """Read the campaign's flight folders; write ``table.md`` and ``summary.csv``."""
    errors = errors or {}
    several = len(spec.arms()) > 1
    succ: dict[tuple, tuple[int, int]] = {}
    reasons: dict[str, int] = {}
    rows = []
    for obj, speed, seed, name, arm in spec.flights():
        path = out / "flights" / name
        if is_flight_dir(path):
            meta = read_flight_metadata(path)
            ok, reason = meta.success, meta.reason
        elif str(path) in errors:
            ok, reason = False, errors[str(path)]
        else:
            continue
        cell = (obj, speed, arm.label) if several else (obj, speed)
        k, n = succ.get(cell, (0, 0))
        succ[cell] = (k + int(ok), n + 1)
        if not ok:
            key = reason.split(":")[0].split("(")[0].strip() or "unknown"
            reasons[key] = reasons.get(key, 0) + 1
        rows.append(
            {
                "object": obj,
                "speed_m_s": speed,
                "setup": arm.label,
                "seed": seed,
                "success": int(ok),
                "reason": reason,
                "flight": name,
            }
        )
    table = format_table(spec, succ)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=["object", "speed_m_s", "setup", "seed", "success", "reason", "flight"])
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(out / "summary.csv", buf.getvalue())
    notes = "".join(f"- {r}: {n}\n" for r, n in sorted(reasons.items(), key=lambda x: -x[1]))
    atomic_write_text(out / "table.md", table + ("\nFailures by reason:\n\n" + notes if notes else ""))
    return CampaignResult(out, table, succ, reasons)


def format_table(spec: CampaignSpec, succ: dict[tuple, tuple[int, int]]) -> str:
    """The paper's layout (its Table 1): one row per object (and setup: target motion, swept value), one column
    per grasp speed, cells ``successes/trials``."""
    arms = spec.arms()
    several = len(arms) > 1
    head = "| object | " + ("setup | " if several else "") + " | ".join(f"{s:g} m/s" for s in spec.speeds_m_s) + " |"
    sep = "|---|" + ("---|" if several else "") + "---|" * len(spec.speeds_m_s)
    if several:
        title = (
            f"Grasp success, {spec.mode} mode, {spec.keypoints} keypoints ({spec.trials} seeded trials per cell"
            + (f"; scenario {spec.scenario}" if spec.scenario else "")
            + ")"
        )
    else:
        target = arms[0].label if arms[0].sweep_key is None else arms[0].label.split(", ")[0]
        title = (
            f"Grasp success, {spec.mode} mode, {target} target, {spec.keypoints} keypoints "
            f"({spec.trials} seeded trials per cell"
            + (f"; scenario {spec.scenario}" if spec.scenario else "")
            + (f"; {spec.sweep_key}={value_text(spec.sweep_values[0])}" if spec.sweep_key else "")
            + ")"
        )
    if spec.target != "static":
        title += "; grasp speeds relative to the target"
    lines = [title, "", head, sep]
    for o in spec.objects:
        for arm in arms:
            cells = []
            for s in spec.speeds_m_s:
                k, n = succ.get((o, s, arm.label) if several else (o, s), (0, 0))
                cells.append(f"{k}/{n}" if n else "-")
            lines.append(f"| {o} | " + (f"{arm.label} | " if several else "") + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
