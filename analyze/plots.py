"""PNG figures of the report (matplotlib, Agg backend; no display needed)."""

from __future__ import annotations

import pathlib

import numpy as np

from .campaign import SuccessRow
from .grasp import AXES
from .tracking import TrackingAggregate


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _readable_y(ax, min_span: float = 1.0) -> None:
    """No offset notation, and at least ``min_span`` (cm) of y range so constant errors read plainly."""
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")
    lo, hi = ax.get_ylim()
    if hi - lo < min_span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - min_span / 2, mid + min_span / 2)


def _save(fig, path: pathlib.Path) -> pathlib.Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return path


def plot_tracking(
    groups: dict[str, TrackingAggregate] | TrackingAggregate,
    path: pathlib.Path,
    title: str = "tracking error (estimate - setpoint)",
) -> pathlib.Path:
    """Position (and velocity) tracking error vs time to grasp, mean +- std over the flights of each
    group (e.g. one per speed, as the paper's Fig. 4D-G)."""
    if isinstance(groups, TrackingAggregate):
        groups = {"all": groups}
    plt = _plt()
    rows = 2 if any(len(a.velocity_mean_m_s) for a in groups.values()) else 1
    fig, axs = plt.subplots(rows, 3, figsize=(11, 3.2 * rows), squeeze=False, sharex=True)
    for label, agg in groups.items():
        series = [(agg.position_mean_m, agg.position_std_m), (agg.velocity_mean_m_s, agg.velocity_std_m_s)]
        for r in range(rows):
            m, s = series[r]
            if not len(m):
                continue
            for k in range(3):
                (line,) = axs[r, k].plot(agg.t_rel_s, 100.0 * m[:, k], label=f"{label} (n = {agg.n_flights})")
                axs[r, k].fill_between(
                    agg.t_rel_s,
                    100.0 * (m[:, k] - s[:, k]),
                    100.0 * (m[:, k] + s[:, k]),
                    alpha=0.25,
                    color=line.get_color(),
                )
    for r in range(rows):
        for k, ax_name in enumerate(AXES):
            ax = axs[r, k]
            ax.axvline(0.0, color="k", lw=0.8, ls="--")
            _readable_y(ax)
            ax.set_title(f"{ax_name} ({'position' if r == 0 else 'velocity'})", fontsize=9)
            ax.set_ylabel("cm" if r == 0 else "cm/s")
            if r == rows - 1:
                ax.set_xlabel("time to grasp (s)")
    if len(groups) > 1 or next(iter(groups)) != "all":
        axs[0, 0].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def plot_drift(curves: list[tuple[str, np.ndarray, np.ndarray]], path: pathlib.Path) -> pathlib.Path:
    """Aligned VIO error (estimate - mocap) per grasp axis over the alignment window, one line per flight."""
    plt = _plt()
    fig, axs = plt.subplots(1, 3, figsize=(11, 3.2), sharex=True)
    for name, t_rel, err in curves:
        for k in range(3):
            axs[k].plot(t_rel, 100.0 * err[:, k], lw=0.8, label=name if k == 0 else None)
    for k, ax_name in enumerate(AXES):
        axs[k].set_title(f"drift, {ax_name}", fontsize=9)
        axs[k].set_xlabel("time to grasp (s)")
        axs[k].set_ylabel("cm")
        _readable_y(axs[k])
    if 0 < len(curves) <= 8:
        axs[0].legend(fontsize=6)
    return _save(fig, path)


def plot_success(rows: list[SuccessRow], path: pathlib.Path) -> pathlib.Path:
    """Success rate per speed, one panel per object and one bar per mode side by side, as the paper's Fig. 4A."""
    plt = _plt()
    objects = list(dict.fromkeys(r.object for r in rows))
    modes = list(dict.fromkeys(r.mode for r in rows))
    fig, axs = plt.subplots(1, len(objects), figsize=(max(5.0, 3.6 * len(objects)), 3.4), squeeze=False)
    width = 0.8 / len(modes)
    for ax, obj in zip(axs[0], objects):
        mine = [r for r in rows if r.object == obj]
        speeds = sorted({r.speed_m_s for r in mine}, key=lambda v: (v != v, v))  # NaN (unknown speed) last
        for j, mode in enumerate(modes):
            for i, v in enumerate(speeds):
                hit = [
                    r for r in mine if r.mode == mode and (r.speed_m_s == v or (v != v and r.speed_m_s != r.speed_m_s))
                ]
                if not hit:
                    continue
                r = hit[0]
                x = i + (j - (len(modes) - 1) / 2) * width
                ax.bar(x, 100.0 * r.rate, width, color=f"C{j}", label=mode if i == 0 else None)
                ax.text(x, 100.0 * r.rate + 1, f"{r.successes}/{r.trials}", ha="center", fontsize=6)
        ax.set_xticks(range(len(speeds)), [f"{v:g} m/s" for v in speeds], fontsize=8)
        ax.set_ylim(0, 115)
        ax.set_title(obj, fontsize=9)
        ax.set_ylabel("success (%)")
    handles, labels = axs[0][0].get_legend_handles_labels()
    for ax in axs[0][1:]:
        h, lab = ax.get_legend_handles_labels()
        handles += [x for x, n in zip(h, lab) if n not in labels]
        labels += [n for n in lab if n not in labels]
    fig.legend(handles, labels, loc="upper center", ncol=len(modes), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.86))
    return _save(fig, path)


def plot_error_budget(groups: list[tuple[str, np.ndarray, np.ndarray]], path: pathlib.Path) -> pathlib.Path:
    """Worst-case total error per axis per flight (dots) against the S1 bound (bar) of each group."""
    plt = _plt()
    fig, axs = plt.subplots(1, 3, figsize=(11, 3.4))
    for k, ax_name in enumerate(AXES):
        ax = axs[k]
        for i, (_label, totals, bound) in enumerate(groups):
            ax.bar(i, 100.0 * bound[k], color="0.85", edgecolor="0.5")
            ax.plot(np.full(len(totals), i), 100.0 * totals[:, k], "o", ms=3)
        ax.set_xticks(range(len(groups)), [g[0] for g in groups], fontsize=7, rotation=30)
        ax.set_title(f"worst case vs bound, {ax_name}", fontsize=9)
        ax.set_ylabel("cm")
    return _save(fig, path)


def plot_sweep(rows: list[dict], path: pathlib.Path) -> pathlib.Path:
    """Success rate against the swept config value (``fly campaign --sweep``): one panel per (swept key, object),
    one line per (speed, mode); numeric values on a numeric axis, others as categories; each point labelled
    successes/trials."""
    plt = _plt()
    panels = list(dict.fromkeys((r["key"], r["object"]) for r in rows))
    keys = list(dict.fromkeys(k for k, _ in panels))
    objects = list(dict.fromkeys(o for _, o in panels))
    fig, axs = plt.subplots(
        len(keys), len(objects), figsize=(3.6 * len(objects) + 0.6, 2.8 * len(keys) + 0.4), squeeze=False
    )
    for i, key in enumerate(keys):
        mine = [r for r in rows if r["key"] == key]
        numeric = all(isinstance(r["value"], (int, float)) and not isinstance(r["value"], bool) for r in mine)
        cats = list(dict.fromkeys(str(r["value"]) for r in mine))
        for j, obj in enumerate(objects):
            ax = axs[i][j]
            groups: dict[tuple, list[dict]] = {}
            for r in mine:
                if r["object"] == obj:
                    groups.setdefault((r["speed_m_s"], r["mode"]), []).append(r)
            for (speed, mode), rs in groups.items():
                rs = sorted(rs, key=lambda r: r["value"]) if numeric else rs
                x = [r["value"] if numeric else cats.index(str(r["value"])) for r in rs]
                y = [100.0 * r["rate"] for r in rs]
                ax.plot(x, y, "o-", label=f"{speed:g} m/s {mode}")
                for xi, yi, r in zip(x, y, rs):
                    ax.annotate(
                        f"{r['successes']}/{r['trials']}",
                        (xi, yi),
                        textcoords="offset points",
                        xytext=(0, 4),
                        ha="center",
                        fontsize=6,
                    )
            if not numeric:
                ax.set_xticks(range(len(cats)), cats, fontsize=7)
            ax.set_title(obj, fontsize=9)
            ax.set_xlabel(key, fontsize=7)
            ax.set_ylim(-5, 115)
            if j == 0:
                ax.set_ylabel("success (%)")
            if groups:
                ax.legend(fontsize=6)
    fig.suptitle("grasp success against the swept parameter", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)
