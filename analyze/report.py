"""``softdrone analyze report``: flights, campaigns or PX4 ULogs -> tables, plots, Markdown, HTML and a summary JSON.

Inputs: flight folders, campaign folders (every flight folder inside; with ``campaign.yaml`` the cells that
are not complete are listed, :mod:`analyze.completeness`) and PX4 ``.ulg`` files (each analysed on its own:
grasp time from its gripper command, drift against its simulation truth; no object, so no bounds, and no
trial of the success table). A flight folder's own ULog (``FLIGHT/*.ulg`` or ``FLIGHT.ulg``) gives it the
simulation truth, lined up in time and frame automatically (:mod:`analyze.pairing`). A flight that cannot be
read is listed with the reason, on the terminal as in the report.

Output folder (written atomically; refused if it exists unless ``overwrite``)::

    <out>/summary.json     schema ``softdrone.analysis/1`` (below)
    <out>/report.md        tables + figures (relative PNG links)
    <out>/report.html      the same, figures embedded (base64), one self-contained file
    <out>/*.png            success.png, tracking.png, tracking_ground_truth.png, drift.png, bounds.png,
                           sweep.png (success against the swept config value of a ``fly campaign --sweep``)
    <out>/config.yaml      the resolved options of this run

``summary.json`` (all lengths m, angles deg, times s; grasp-frame axes ``longitudinal``,
``lateral``, ``vertical``; ``null`` where a value does not exist, never NaN)::

    schema: "softdrone.analysis/1"
    inputs: [str]                    the paths given
    options: {window_s: float|null}  alignment window (null = all)
    flights: [                       one per flight folder or PX4 .ulg
      {path, object, speed_m_s, mode, outcome, reason, t_grasp_s,
       drift: {t_grasp_s, window_s, clock_offset_s, max_diff_s, n_poses,
               ape_m: {rmse, mean, median, std, min, max, sse},
               drift_at_grasp_m: {axis: float}, drift_at_grasp_norm_m, drift_at_grasp_t_rel_s,
               alignment: {spread_m: [3], spread_ratio, noise_m, roll_about_line_std_deg,
                           ill_conditioned: bool}} | null,
       tracking: {estimate|ground_truth: {against, n, position_error_at_grasp_m: {axis},
                  position_error_rms_m: {axis}, velocity_error_at_grasp_m_s: {axis}?}},
       pose: {t_plan_s, translation_error_m: {axis}, translation_error_norm_m,
              rotation_error_deg, yaw_error_deg} | null,
       bounds_m: {axis} | null,
       worst_case: {total_m: {axis}, bounds_m: {axis}, outside: {axis: bool},
                    components_m: {pose|drift|tracking: {axis}}} | null,
       notes: [str]}                 why a part is missing
    ]
    success_table: [{object, speed_m_s, mode, successes, trials, rate}]
    tables:                          one row per (object, speed_m_s, mode) with data
      drift:    [{object, speed_m_s, mode, n, mean_m: {axis}, std_m: {axis}, ape_rmse_mean_m}]
      tracking: [{object, speed_m_s, mode, n, mean_m: {axis}, std_m: {axis}}]           estimate - setpoint at grasp
      tracking_ground_truth: [same]                                                     truth - setpoint at grasp
      pose:     [{object, speed_m_s, mode, n, mean_m: {axis}, std_m: {axis}, rotation_mean_deg, yaw_mean_deg}]
      bounds:   [{object, speed_m_s, mode, n, bounds_m: {axis}, worst_m: {axis}, outside: {axis: int}}]
    tracking_curves: {t_rel_s: [float], mean_m: [[l, t, v]], std_m: [[l, t, v]], n_flights} | null
    completeness: [{campaign, object, setup, speed_m_s, trials, complete: int, incomplete: [name], missing: [name],
                    line}]           every cell of each campaign folder given (its campaign.yaml)
    sweeps: [{key, value, object, speed_m_s, mode, successes, trials, rate}]   flights of swept campaigns
    unreadable: [{path, reason}]     flights that could not be read (listed, not analysed)
    plots: [str]                     PNG file names
"""

from __future__ import annotations

import base64
import dataclasses
import html
import math
import pathlib
from dataclasses import dataclass

import numpy as np

from softdrone_core.errors import AnalyzeInputError, InputError
from softdrone_core.io import atomic_output_dir, atomic_write_text, check_output, write_json, write_yaml
from softdrone_core.progress import track
from softdrone_core.version import softdrone_version

from . import plots
from .campaign import find_flights, success_table
from .drift import WINDOW_S
from .flight import FlightAnalysis, analyze_flight
from .grasp import AXES
from .tracking import aggregate_tracking

SCHEMA = "softdrone.analysis/1"


@dataclass(frozen=True)
class ReportResult:
    json_path: pathlib.Path
    md_path: pathlib.Path
    html_path: pathlib.Path
    plots: list[pathlib.Path]
    summary: dict
    problems: list[str] = dataclasses.field(default_factory=list)  # incomplete cells, unreadable flights


def _axes(v) -> dict[str, float]:
    return dict(zip(AXES, (float(x) for x in v)))


def _key_order(key: tuple) -> tuple:
    """Sort by object, mode, speed (an unknown speed last)."""
    return key[0], key[2], math.inf if key[1] is None else key[1]


def _speed_text(v: float | None) -> str:
    return "-" if v is None else f"{v:g}"


def _group(analyses: list[FlightAnalysis], value) -> list[tuple[tuple, list]]:
    groups: dict[tuple, list] = {}
    for a in analyses:
        v = value(a)
        if v is not None:
            groups.setdefault(a.key, []).append(v)
    return sorted(groups.items(), key=lambda kv: _key_order(kv[0]))


def _row(key: tuple, n: int) -> dict:
    return {"object": key[0], "speed_m_s": key[1], "mode": key[2], "n": n}


def _mean_std_rows(analyses, value) -> list[dict]:
    rows = []
    for key, vals in _group(analyses, value):
        X = np.array(vals, dtype=float).reshape(len(vals), 3)
        r = _row(key, len(vals))
        r["mean_m"] = _axes(X.mean(0))
        r["std_m"] = _axes(X.std(0, ddof=1) if len(X) > 1 else np.zeros(3))
        rows.append(r)
    return rows


def build_tables(analyses: list[FlightAnalysis]) -> dict[str, list[dict]]:
    """The error tables (rows by object, speed, mode); only flights that have the value count."""
    drift = _mean_std_rows(analyses, lambda a: a.drift.drift_at_grasp_grasp_m if a.drift else None)
    for row, (_key, vals) in zip(drift, _group(analyses, lambda a: a.drift.ape["rmse"] if a.drift else None)):
        row["ape_rmse_mean_m"] = float(np.mean(vals))
    tracking = _mean_std_rows(
        analyses, lambda a: a.tracking["estimate"].at_grasp_position_m if "estimate" in a.tracking else None
    )
    tracking_gt = _mean_std_rows(
        analyses, lambda a: a.tracking["ground_truth"].at_grasp_position_m if "ground_truth" in a.tracking else None
    )
    pose = _mean_std_rows(analyses, lambda a: a.pose.translation_error_grasp_m if a.pose else None)
    for row, (_key, vals) in zip(pose, _group(analyses, lambda a: a.pose)):
        row["rotation_mean_deg"] = float(np.degrees(np.mean([p.rotation_error_rad for p in vals])))
        row["yaw_mean_deg"] = float(np.degrees(np.mean([abs(p.yaw_error_rad) for p in vals])))
    bounds = []
    for key, vals in _group(analyses, lambda a: a.worst):
        totals = np.array([w.total_m for w in vals])
        r = _row(key, len(vals))
        r["bounds_m"] = vals[0].bounds.as_dict()
        r["worst_m"] = _axes(totals.max(0))
        r["outside"] = dict(zip(AXES, (int(x) for x in np.sum([w.outside for w in vals], axis=0))))
        bounds.append(r)
    return {"drift": drift, "tracking": tracking, "tracking_ground_truth": tracking_gt, "pose": pose, "bounds": bounds}


def _check_finite(obj, where: str = "summary") -> None:
    """Refuse a NaN/inf anywhere in the summary: a missing value must be null with a note."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            _check_finite(v, f"{where}.{k}")
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            _check_finite(v, f"{where}[{i}]")
    elif isinstance(obj, float) and not math.isfinite(obj):
        raise AnalyzeInputError(f"report: non-finite value at {where}")


def _nan_to_none(a: np.ndarray) -> list:
    return [[None if not np.isfinite(x) else float(x) for x in row] for row in a]


UNREADABLE = "unreadable: "  # the note of a flight that could not be read


def problems(summary: dict) -> list[str]:
    """One line per campaign cell that is not complete and per unreadable flight (terminal and report)."""
    lines = [c["line"] for c in summary.get("completeness", []) if c["incomplete"] or c["missing"]]
    lines += [f"unreadable flight {u['path']}: {u['reason']}" for u in summary.get("unreadable", [])]
    return lines


def summarize(
    inputs: list[pathlib.Path], analyses: list[FlightAnalysis], window_s: float | None, completeness: list | None = None
) -> dict:
    tracked = [a.tracking["estimate"] for a in analyses if "estimate" in a.tracking]
    flown = [a for a in analyses if a.metadata and a.kind == "flight"]
    curves = None
    if tracked:
        agg = aggregate_tracking(tracked)
        curves = {
            "t_rel_s": [float(x) for x in agg.t_rel_s],
            "mean_m": _nan_to_none(agg.position_mean_m),
            "std_m": _nan_to_none(agg.position_std_m),
            "n_flights": agg.n_flights,
        }
    summary = {
        "schema": SCHEMA,
        "softdrone_version": softdrone_version(),
        "inputs": [str(p) for p in inputs],
        "options": {"window_s": window_s},
        "flights": [a.summary() for a in analyses],
        "success_table": [r.as_dict() for r in success_table([a.metadata for a in flown], [a.setup for a in flown])],
        "sweeps": sweep_rows(flown),
        "tables": build_tables(analyses),
        "tracking_curves": curves,
        "completeness": [{**c.as_dict(), "line": c.line()} for c in (completeness or [])],
        "unreadable": [
            {"path": str(a.path), "reason": n[len(UNREADABLE) :]}
            for a in analyses
            for n in a.notes
            if n.startswith(UNREADABLE)
        ],
        "plots": [],
    }
    _check_finite(summary)
    return summary


def value_text(v) -> str:
    """A swept config value as fly campaign's table shows it (numbers %g, lists comma-joined)."""
    if isinstance(v, bool) or v is None:
        return str(v).lower()
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(value_text(x) for x in v) + "]"
    return str(v)


def sweep_rows(analyses: list[FlightAnalysis]) -> list[dict]:
    """Success per swept value, by (key, object, speed, mode without the value), in the order of the values."""
    from .campaign import flight_key

    groups: dict[tuple, dict[str, list]] = {}
    for a in analyses:
        if not a.sweep:
            continue
        key, value, order = (*a.sweep, 0)[:3]
        obj, speed, mode = flight_key(a.metadata)
        g = groups.setdefault((key, obj, speed, mode), {})
        g.setdefault(value_text(value), [value, [], order])[1].append(a.outcome == "success")
    rows = []
    for (key, obj, speed, mode), by in groups.items():
        items = sorted(by.items(), key=lambda kv: kv[1][2])  # the campaign's order of the values
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v, _, _ in by.values()):
            items.sort(key=lambda kv: kv[1][0])
        for text, (value, oks, _) in items:
            rows.append(
                {
                    "key": key,
                    "value": value if isinstance(value, (int, float, str, bool)) else text,
                    "object": obj,
                    "speed_m_s": speed,
                    "mode": mode,
                    "successes": int(sum(oks)),
                    "trials": len(oks),
                    "rate": sum(oks) / len(oks),
                }
            )
    return rows


# ---------------------------------------------------------------------------
# Markdown / HTML
# ---------------------------------------------------------------------------
def _cm(x: float) -> str:
    return f"{100.0 * x:.1f}"


def _pm(row: dict, axis: str) -> str:
    if row["n"] < 2:  # one flight: no spread to show
        return _cm(row["mean_m"][axis])
    return f"{_cm(row['mean_m'][axis])} ± {_cm(row['std_m'][axis])}"


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def _key_cells(r: dict) -> list[str]:
    return [r["object"], _speed_text(r["speed_m_s"]), r["mode"], str(r["n"] if "n" in r else r["trials"])]


def success_by_mode(rows: list[dict]) -> tuple[list[str], list[list[str]]] | None:
    """The success table pivoted to one row per (object, mode) and one column per speed, so that the modes (the
    learned detector, oracle keypoints, mocap, ...) read side by side; None when there is one mode only."""
    modes = list(dict.fromkeys(r["mode"] for r in rows))
    if len(modes) < 2:
        return None
    speeds = sorted({r["speed_m_s"] for r in rows if r["speed_m_s"] == r["speed_m_s"]})  # NaN (unknown) left out
    cells = {(r["object"], r["mode"], r["speed_m_s"]): f"{r['successes']}/{r['trials']}" for r in rows}
    objects = list(dict.fromkeys(r["object"] for r in rows))
    body = [[o, m] + [cells.get((o, m, v), "-") for v in speeds] for o in objects for m in modes]
    return ["object", "mode"] + [f"{v:g} m/s" for v in speeds], [r for r in body if any(c != "-" for c in r[2:])]


def markdown(summary: dict, plot_names: list[str]) -> str:
    t = summary["tables"]
    parts = [
        f"# softdrone analysis report\n\nInputs: {', '.join(summary['inputs'])}  \n"
        f"Flights: {len(summary['flights'])}; alignment window: "
        f"{'all' if summary['options']['window_s'] is None else str(summary['options']['window_s']) + ' s'} "
        "before the grasp. Errors in cm in the grasp frame (longitudinal, lateral, vertical), mean ± std.\n"
    ]
    trouble = problems(summary)
    if trouble:
        parts.append("## Incomplete inputs\n")
        parts += [f"- {line}" for line in trouble]
        parts.append("")
    parts.append("## Success (Fig. 4A layout)\n")
    parts.append(
        _md_table(
            ["object", "speed m/s", "mode", "trials", "successes", "rate"],
            [
                [
                    r["object"],
                    f"{r['speed_m_s']:g}",
                    r["mode"],
                    str(r["trials"]),
                    str(r["successes"]),
                    f"{100 * r['rate']:.0f} %",
                ]
                for r in summary["success_table"]
            ],
        )
    )
    pivot = success_by_mode(summary["success_table"])
    if pivot is not None:
        parts.append("\n\n### Side by side: success per object and mode (successes/trials)\n")
        parts.append(_md_table(*pivot))
    head = ["object", "speed m/s", "mode", "n", "longitudinal", "lateral", "vertical"]
    parts.append("\n\n## VIO drift at grasp (evo SE(3) alignment)\n")
    parts.append(
        _md_table(
            head + ["APE rmse"],
            [_key_cells(r) + [_pm(r, a) for a in AXES] + [_cm(r["ape_rmse_mean_m"])] for r in t["drift"]],
        )
        if t["drift"]
        else "_no flight with VIO and ground truth_"
    )
    parts.append("\n\n## Tracking error at grasp (estimate - setpoint)\n")
    parts.append(
        _md_table(head, [_key_cells(r) + [_pm(r, a) for a in AXES] for r in t["tracking"]])
        if t["tracking"]
        else "_no flight with setpoints and an estimate_"
    )
    if t["tracking_ground_truth"]:
        parts.append("\n\n### Tracking error at grasp (ground truth - setpoint)\n")
        parts.append(_md_table(head, [_key_cells(r) + [_pm(r, a) for a in AXES] for r in t["tracking_ground_truth"]]))
    parts.append("\n\n## Target-pose error at planning time (estimate - truth)\n")
    parts.append(
        _md_table(
            head + ["rotation deg", "|yaw| deg"],
            [
                _key_cells(r)
                + [_pm(r, a) for a in AXES]
                + [f"{r['rotation_mean_deg']:.1f}", f"{r['yaw_mean_deg']:.1f}"]
                for r in t["pose"]
            ],
        )
        if t["pose"]
        else "_no flight with target estimate and truth_"
    )
    parts.append(
        "\n\n## Worst-case error vs gripper bounds (Supplementary Text S1)\n\n"
        "Worst case = |pose| + |drift| + |tracking| per axis; cells: worst over the flights / bound "
        "(flights outside the bound).\n\n"
    )
    parts.append(
        _md_table(
            ["object", "speed m/s", "mode", "n"] + list(AXES),
            [
                _key_cells(r) + [f"{_cm(r['worst_m'][a])} / {_cm(r['bounds_m'][a])} ({r['outside'][a]})" for a in AXES]
                for r in t["bounds"]
            ],
        )
        if t["bounds"]
        else "_no flight with error terms and object dimensions_"
    )
    if summary.get("sweeps"):
        parts.append("\n\n## Sensitivity (fly campaign --sweep)\n")
        parts.append(
            _md_table(
                ["key", "value", "object", "speed m/s", "mode", "trials", "successes", "rate"],
                [
                    [
                        r["key"],
                        value_text(r["value"]),
                        r["object"],
                        f"{r['speed_m_s']:g}",
                        r["mode"],
                        str(r["trials"]),
                        str(r["successes"]),
                        f"{100 * r['rate']:.0f} %",
                    ]
                    for r in summary["sweeps"]
                ],
            )
        )
    parts.append("\n\n## Figures\n")
    parts += [f"\n![{n}]({n})\n" for n in plot_names]
    notes = [(f["path"], n) for f in summary["flights"] for n in f["notes"]]
    if notes:
        parts.append("\n## Notes (parts of flights left out)\n")
        parts += [f"- `{pathlib.Path(p).name}`: {n}" for p, n in notes]
    return "\n".join(parts) + "\n"


def html_report(md_text: str, out: pathlib.Path) -> str:
    """Markdown -> self-contained HTML (figures inlined as base64)."""
    body: list[str] = []
    lines = md_text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([c.strip() for c in lines[i].strip("|").split("|")])
                i += 1
            head, data = rows[0], rows[2:]
            body.append(
                "<table><tr>"
                + "".join(f"<th>{html.escape(c)}</th>" for c in head)
                + "</tr>"
                + "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in data)
                + "</table>"
            )
            continue
        if line.startswith("!["):
            name = line[line.index("(") + 1 : line.rindex(")")]
            data = base64.b64encode((out / name).read_bytes()).decode("ascii")
            body.append(f'<p><img alt="{html.escape(name)}" src="data:image/png;base64,{data}"></p>')
        elif line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{html.escape(line.lstrip('#').strip())}</h{level}>")
        elif line.startswith("- "):
            body.append(f"<li>{html.escape(line[2:])}</li>")
        elif line.strip():
            body.append(f"<p>{html.escape(line.strip().strip('_'))}</p>")
        i += 1
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #999;padding:2px 6px;font-size:13px}img{max-width:100%}"
    )
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>softdrone analysis</title>"
        f"<style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n"
    )


def write_plots(analyses: list[FlightAnalysis], summary: dict, out: pathlib.Path) -> list[pathlib.Path]:
    from .campaign import SuccessRow

    paths = []
    rows = [
        SuccessRow(r["object"], r["speed_m_s"], r["mode"], r["successes"], r["trials"])
        for r in summary["success_table"]
    ]
    if rows:
        paths.append(plots.plot_success(rows, out / "success.png"))
    if summary.get("sweeps"):
        paths.append(plots.plot_sweep(summary["sweeps"], out / "sweep.png"))
    for name, fname in (("estimate", "tracking.png"), ("ground_truth", "tracking_ground_truth.png")):
        by_speed: dict[float, list] = {}
        for a in analyses:
            if name in a.tracking:
                by_speed.setdefault(a.key[1], []).append(a.tracking[name])  # None: a ULog's unknown speed
        if by_speed:  # one curve per speed, as the paper's Fig. 4D-G
            aggs = {
                f"{_speed_text(v)} m/s": aggregate_tracking(res)
                for v, res in sorted(by_speed.items(), key=lambda kv: math.inf if kv[0] is None else kv[0])
            }
            paths.append(
                plots.plot_tracking(
                    aggs, out / fname, title=f"tracking error ({name.replace('_', ' ')} - setpoint), mean ± std"
                )
            )
    curves = [(a.path.name, a.drift.t_rel_s, a.drift.errors_grasp_m) for a in analyses if a.drift]
    if curves:
        paths.append(plots.plot_drift(curves, out / "drift.png"))
    groups: dict[tuple, list] = {}
    for a in analyses:
        if a.worst is not None:
            groups.setdefault(a.key, []).append(a.worst)
    if groups:
        paths.append(
            plots.plot_error_budget(
                [
                    (f"{k[0]} {_speed_text(k[1])}", np.array([w.total_m for w in v]), v[0].bounds.as_array())
                    for k, v in sorted(groups.items(), key=lambda kv: _key_order(kv[0]))
                ],
                out / "bounds.png",
            )
        )
    return paths


def _inputs(inputs: list[pathlib.Path]) -> tuple[list[pathlib.Path], list]:
    """(flight folders and PX4 .ulg files to analyse, the campaign cells of every campaign folder given).

    A ``.ulg`` given next to its own flight folder (:func:`analyze.pairing.paired_ulog`) is not analysed on
    its own: it gives that flight its truth."""
    from .completeness import CampaignPlanError, campaign_status
    from .pairing import paired_ulog

    paths = [pathlib.Path(p) for p in inputs]
    ulogs = [p for p in paths if p.is_file() and p.suffix.lower() == ".ulg"]
    for p in paths:
        if not p.exists():
            raise AnalyzeInputError(f"input not found: {p}")
        if p.is_file() and p not in ulogs:
            raise AnalyzeInputError(f"{p}: not a flight folder, a campaign folder or a PX4 .ulg file")
    others = [p for p in paths if p not in ulogs]
    flights = find_flights(others) if others else []
    paired = {paired_ulog(f) for f in flights} - {None}
    cells = []
    for p in others:
        for folder in dict.fromkeys([p, p.parent] if p.name == "flights" else [p]):
            try:
                cells += campaign_status(folder)
            except CampaignPlanError as exc:
                raise AnalyzeInputError(str(exc)) from None
    return flights + [u for u in dict.fromkeys(ulogs) if u not in paired], cells


def _swept(inputs: list[pathlib.Path]) -> dict[pathlib.Path, tuple[str, object, int]]:
    """Flight folder -> (swept key, value, its place in the plan) for the flights of every swept campaign given."""
    from .completeness import CampaignPlanError, flight_setups

    out: dict[pathlib.Path, tuple[str, object, int]] = {}
    for p in map(pathlib.Path, inputs):
        if p.is_dir():
            for folder in dict.fromkeys([p, p.parent] if p.name == "flights" else [p]):
                try:
                    out.update({k.resolve(): v for k, v in flight_setups(folder).items()})
                except CampaignPlanError as exc:
                    raise AnalyzeInputError(str(exc)) from None
    return out


def _analyze_or_note(path: pathlib.Path, window_s: float | None) -> FlightAnalysis:
    """A damaged flight does not stop a campaign report: it is listed with the reason (and still counted
    in the success table when its flight.yaml is readable)."""
    from softdrone_core import flightlog

    try:
        return analyze_flight(path, window_s=window_s)
    except InputError as exc:
        try:
            meta = flightlog.read_metadata(path)
        except InputError:
            meta = {}
        return FlightAnalysis(
            path,
            meta,
            None,
            None,
            notes=(f"{UNREADABLE}{exc}",),
            kind="ulog" if path.suffix.lower() == ".ulg" else "flight",
        )


def run_report(
    inputs: list[pathlib.Path], out: pathlib.Path, overwrite: bool = False, window_s: float | None = WINDOW_S
) -> ReportResult:
    """Analyse flight folders / campaign folders ``inputs`` and write the report folder ``out``."""
    out = check_output(out, overwrite)  # fail before the (long) analysis, not after
    flights, cells = _inputs(inputs)
    swept = _swept(inputs)
    analyses = [_analyze_or_note(f, window_s) for f in track(flights, "analysing flights")]
    analyses = [
        dataclasses.replace(
            a,
            sweep=swept[a.path.resolve()],
            setup=f"{swept[a.path.resolve()][0]}={value_text(swept[a.path.resolve()][1])}",
        )
        if a.path.resolve() in swept
        else a
        for a in analyses
    ]
    summary = summarize([pathlib.Path(p) for p in inputs], analyses, window_s, cells)
    with atomic_output_dir(out, overwrite) as tmp:
        plot_paths = write_plots(analyses, summary, tmp)
        summary["plots"] = [p.name for p in plot_paths]
        write_json(tmp / "summary.json", summary)
        md = markdown(summary, summary["plots"])
        atomic_write_text(tmp / "report.md", md)
        atomic_write_text(tmp / "report.html", html_report(md, tmp))
        write_yaml(tmp / "config.yaml", {"inputs": summary["inputs"], "window_s": window_s})
    return ReportResult(
        out / "summary.json",
        out / "report.md",
        out / "report.html",
        [out / n for n in summary["plots"]],
        summary,
        problems(summary),
    )
