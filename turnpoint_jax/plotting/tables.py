"""The paper's Tables 3-4 as bars, next to this code's runs of the same experiments."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from turnpoint_jax.plotting.common import PALETTE, labelled_reports, styled

#: Tables 3-4 of the paper (its section 6): path length [m] and time [s] per experiment and method.
PAPER_TABLES: dict[str, dict[str, tuple[float, float]]] = {
    "paper_1a": {"paper: this method": (8.0, 25.5), "paper: CVM": (8.5, 27.0), "paper: VFH": (8.2, 27.3)},
    "paper_1b": {"paper: this method": (7.5, 23.4), "paper: CVM": (8.1, 25.0), "paper: VFH": (7.9, 25.4)},
    "paper_2a": {"paper: this method": (11.0, 34.6), "paper: CVM": (12.2, 36.5), "paper: VFH": (12.0, 36.8)},
    "paper_2b": {"paper: this method": (11.4, 35.8), "paper: CVM": (12.6, 38.2), "paper: VFH": (11.8, 38.7)},
}


@styled
def paper_tables_figure(reports, *, reference: Mapping[str, Mapping[str, tuple]] | None = None) -> Figure:
    """The paper's Tables 3-4 as bars, next to this code's runs of the same experiments.

    Two panels, path length [m] and time to goal [s], one group of bars per experiment: the paper's
    three methods (hatched) and each measured planner (solid). A run that did not reach the goal has no
    bar but an "x" at the axis.

    Args:
        reports: an eval report of ``builtin:paper`` or ``{planner label: report}``; worlds are matched by
            name with the keys of ``reference``.
        reference: ``{world: {method: (path [m], time [s])}}`` (default: ``PAPER_TABLES``).
    """
    reports = labelled_reports(reports)
    reference = PAPER_TABLES if reference is None else reference
    worlds = list(reference)
    methods = list(dict.fromkeys(m for w in worlds for m in reference[w]))
    measured = list(reports)
    series = len(methods) + len(measured)
    width = 0.8 / max(series, 1)
    fig = Figure(figsize=(11.0, 4.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    x = np.arange(len(worlds))
    for k, (ax, unit) in enumerate(zip(axes, ("path length [m]", "time to goal [s]"), strict=True)):
        for j, method in enumerate(methods):
            values = [reference[w].get(method, (np.nan, np.nan))[k] for w in worlds]
            ax.bar(
                x - 0.4 + (j + 0.5) * width,
                values,
                width,
                color="white",
                edgecolor=PALETTE[j % len(PALETTE)],
                hatch="///",
                linewidth=1.0,
                label=method,
            )
        for j, label in enumerate(measured):
            rows = {r["name"]: r for r in reports[label]["worlds"]}
            values, missing = [], []
            for i, w in enumerate(worlds):
                r = rows.get(w)
                ok = r is not None and r.get("reached") and r.get("time_to_goal_s") is not None
                values.append((r["path_length_m"] if k == 0 else r["time_to_goal_s"]) if ok else np.nan)
                if not ok:
                    missing.append(i)
            colour = PALETTE[(len(methods) + j) % len(PALETTE)]
            pos = x - 0.4 + (len(methods) + j + 0.5) * width
            ax.bar(pos, values, width, color=colour, label=label)
            if missing:
                ax.plot(pos[missing], np.zeros(len(missing)), "x", color=colour, markersize=7, clip_on=False)
        ax.set_xticks(x, worlds)
        ax.set_xlabel("experiment")
        ax.set_ylabel(unit)
        ax.grid(True, axis="y", alpha=0.3)
        ax.set_title(("Tables 3-4: " if k == 0 else "") + unit.split(" [")[0])
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(
        handles, labels, loc="outside lower center", ncol=min(len(labels), 4), fontsize=7.5, frameon=False
    )
    return fig
