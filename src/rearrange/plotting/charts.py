"""Charts of the experiments: convergence, parameter heatmap, boxplots, solution traces, bars.

Each one reproduces a figure kind of the paper (section 3): convergence of the genetic algorithm
(Fig. 6), mean fitness over the (P(m), P(c)) grid (Fig. 7), planners compared over runs (Fig. 9),
fitness of the constructive algorithm's solutions step by step (Fig. 4) and the total travelled
path of a solution set (Fig. 5). Like :mod:`rearrange.plotting.scene`, every function draws on the
Axes it is given or on a new Agg-backed Figure, returns the Axes, and never changes its inputs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.colors import to_rgba
from numpy.typing import ArrayLike, NDArray

from rearrange.plotting.scene import new_axes

#: Largest number of heatmap cells that still get their value written in them.
ANNOTATE_CELLS = 400


def _series(values: Sequence[float] | ArrayLike) -> NDArray[np.float64]:
    # A float copy: the caller's sequence (list, array, pandas column) is never touched.
    return np.array(values, dtype=float).reshape(-1)


def _palette(n: int) -> list[tuple[float, float, float, float]]:
    """Distinct line colours: ``tab10`` up to 10 series, else evenly spaced ``viridis``."""
    if n <= 10:
        return [to_rgba(colormaps["tab10"](k)) for k in range(n)]
    return [to_rgba(colormaps["viridis"](v)) for v in np.linspace(0.0, 0.95, n)]


def _legend(ax: Axes, n: int) -> None:
    if n == 0:
        return
    if n <= 12:
        ax.legend(fontsize=8, frameon=False)
    else:
        # Many series: a compact legend beside the plot instead of over the curves.
        ax.legend(fontsize=6, frameon=False, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                  ncols=1 + n // 30)


def convergence(curves: Mapping[str, Sequence[float]], ax: Axes | None = None, *,
                ylabel: str = "best fitness \u03a6", xlabel: str = "iteration",
                title: str = "", logy: bool = False) -> Axes:
    """One line per curve over iterations 1, 2, ... (the paper's Fig. 6).

    ``curves`` maps a label (e.g. ``"P(m)=0.3"``) to the per-iteration values (best cost so far);
    curves may differ in length, and NaN values leave gaps (iterations without data).
    """
    if ax is None:
        ax = new_axes((7.0, 4.5))
    colors = _palette(len(curves))
    for color, (label, values) in zip(colors, curves.items(), strict=True):
        y = _series(values)
        ax.plot(np.arange(1, len(y) + 1), y, color=color, linewidth=1.4, label=str(label))
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    _legend(ax, len(curves))
    return ax


def heatmap(values: ArrayLike, xlabels: Sequence[str | float],
            ylabels: Sequence[str | float], ax: Axes | None = None, *, title: str = "",
            xlabel: str = "", ylabel: str = "", cbar_label: str = "", cmap: str = "viridis_r",
            fmt: str = "{:.0f}", annotate: bool | None = None) -> Axes:
    """A grid of values, ``values[i, j]`` at row ``ylabels[i]`` and column ``xlabels[j]`` (Fig. 7).

    Row 0 is drawn at the bottom, so a parameter that grows with the row index grows upwards as
    on a plot's y axis (the paper's P(m) × P(c) map reads that way). NaN cells (no runs) are grey.
    The default colour map is reversed viridis: low cost (good) is bright. Cell values are written
    in when ``annotate`` is True, or by default when there are at most :data:`ANNOTATE_CELLS`.
    """
    data = np.array(values, dtype=float)
    if data.ndim != 2:
        raise ValueError(f"heatmap needs a 2-D array, got shape {data.shape}")
    rows, cols = data.shape
    if len(xlabels) != cols or len(ylabels) != rows:
        raise ValueError(f"{cols} x labels and {rows} y labels needed for shape {data.shape}, "
                         f"got {len(xlabels)} and {len(ylabels)}")
    if ax is None:
        ax = new_axes((max(4.5, 0.55 * cols + 2.5), max(3.5, 0.45 * rows + 1.5)))
    fig = ax.get_figure()
    assert fig is not None
    cm = colormaps[cmap].with_extremes(bad="#d9d9d9")
    masked = np.ma.masked_invalid(data)
    im = ax.imshow(masked, origin="lower", cmap=cm, aspect="auto", interpolation="nearest")
    ax.set_xticks(range(cols), [_tick(v) for v in xlabels], fontsize=8)
    ax.set_yticks(range(rows), [_tick(v) for v in ylabels], fontsize=8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    bar = fig.colorbar(im, ax=ax)
    if cbar_label:
        bar.set_label(cbar_label)
    if annotate if annotate is not None else rows * cols <= ANNOTATE_CELLS:
        finite = data[np.isfinite(data)]
        if finite.size:
            norm = im.norm
            for i in range(rows):
                for j in range(cols):
                    v = data[i, j]
                    if not np.isfinite(v):
                        continue
                    # Text colour follows the cell's brightness, so every value stays readable.
                    r, g, b, _ = cm(norm(v))
                    dark = 0.299 * r + 0.587 * g + 0.114 * b < 0.5
                    ax.text(j, i, fmt.format(v), ha="center", va="center",
                            fontsize=max(4.0, min(8.0, 90.0 / max(rows, cols))),
                            color="white" if dark else "black")
    return ax


def _tick(v: str | float) -> str:
    return f"{v:g}" if isinstance(v, float | int) and not isinstance(v, bool) else str(v)


def boxplots(groups: Mapping[str, Sequence[float]], ax: Axes | None = None, *,
             ylabel: str = "total path", title: str = "", points: bool = True) -> Axes:
    """One box per group (the paper's Fig. 9: planners over 30 runs), with the runs as dots.

    Boxes show quartiles and whiskers at 1.5 IQR; a white diamond marks the mean. With ``points``
    each run is drawn as a dot, spread sideways in a fixed pattern (not at random, so the figure
    is the same every time) to show how many runs there are and where they lie. NaN values (failed
    runs) are left out; a group with none left keeps its place on the axis, empty.
    """
    if ax is None:
        ax = new_axes((max(4.5, 1.1 * len(groups) + 2.0), 4.5))
    labels = [str(k) for k in groups]
    data = [_series(v) for v in groups.values()]
    data = [d[np.isfinite(d)] for d in data]
    pos = np.arange(1, len(data) + 1)
    colors = _palette(len(data))
    filled = [k for k, d in enumerate(data) if d.size]
    if filled:
        bp = ax.boxplot([data[k] for k in filled], positions=pos[filled], widths=0.55,
                        patch_artist=True, showfliers=not points, showmeans=True,
                        meanprops={"marker": "D", "markerfacecolor": "white",
                                   "markeredgecolor": "black", "markersize": 5},
                        medianprops={"color": "black", "linewidth": 1.4})
        for line in bp["medians"]:
            line.set_gid("median")
        for patch, k in zip(bp["boxes"], filled, strict=True):
            c = colors[k]
            patch.set_facecolor((c[0], c[1], c[2], 0.35))
            patch.set_edgecolor(c)
    if points:
        for k in filled:
            d = data[k]
            # Van der Corput offsets: evenly spread, deterministic, any count.
            offs = np.array([_vdc(i) for i in range(len(d))]) - 0.5
            ax.scatter(pos[k] + 0.36 * offs, d, s=10, color=colors[k], alpha=0.75,
                       edgecolors="none", zorder=3)
    ax.set_xticks(pos, labels)
    ax.set_xlim(0.4, len(data) + 0.6)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(True, axis="y", alpha=0.3)
    return ax


def _vdc(i: int) -> float:
    """The ``i``-th term of the base-2 van der Corput sequence, in [0, 1)."""
    out, denom = 0.0, 1.0
    i += 1
    while i:
        denom *= 2
        i, bit = divmod(i, 2)
        out += bit / denom
    return out


def solution_traces(phi: Mapping[str, Sequence[float]], ax: Axes | None = None, *,
                    ylabel: str = "fitness \u03a6", xlabel: str = "iteration",
                    title: str = "") -> Axes:
    """The fitness of several solutions, iteration by iteration (the paper's Fig. 4).

    Each trace starts at iteration 1 (where, in the paper, every solution has the same value: the
    start state's) and ends where its solution is complete, so traces of different lengths show
    the different numbers of steps; the last value of each trace is marked with a dot.
    """
    if ax is None:
        ax = new_axes((7.0, 4.5))
    colors = _palette(len(phi))
    for color, (label, values) in zip(colors, phi.items(), strict=True):
        y = _series(values)
        if not y.size:
            continue
        x = np.arange(1, len(y) + 1)
        ax.plot(x, y, color=color, linewidth=1.1, marker="o", markersize=2.5, label=str(label))
        ax.plot([x[-1]], [y[-1]], marker="o", markersize=6, color=color,
                markeredgecolor="black", markeredgewidth=0.6, linestyle="none")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    _legend(ax, len(phi))
    return ax


def bars(values: Mapping[str, float], ax: Axes | None = None, *, ylabel: str = "total path",
         title: str = "", highlight_min: bool = True) -> Axes:
    """One bar per entry with its value written on top (the paper's Fig. 5).

    With ``highlight_min`` the smallest (best) bar is drawn darker, which is what such a figure is
    read for. Non-finite values get no bar and the label "n/a".
    """
    if ax is None:
        ax = new_axes((min(10.0, max(4.5, 0.3 * len(values) + 2.0)), 4.0))
    labels = [str(k) for k in values]
    y = np.array(list(values.values()), dtype=float)
    x = np.arange(len(y))
    ok = np.isfinite(y)
    base = to_rgba("#4c72b0")
    colors = [base] * len(y)
    if highlight_min and ok.any():
        colors[int(np.flatnonzero(ok)[np.argmin(y[ok])])] = to_rgba("#1a2f5c")
    ax.bar(x[ok], y[ok], color=[colors[k] for k in np.flatnonzero(ok)], width=0.7)
    top = float(y[ok].max()) if ok.any() else 1.0
    fs = max(5.5, min(8.0, 160.0 / max(len(y), 1)))
    for k in range(len(y)):
        text = f"{y[k]:.0f}" if ok[k] else "n/a"
        ax.text(x[k], (y[k] if ok[k] else 0.0) + 0.01 * top, text, ha="center", va="bottom",
                fontsize=fs, rotation=90 if len(y) > 15 else 0)
    ax.set_xticks(x, labels, rotation=90 if len(y) > 15 else 0, fontsize=8)
    ax.set_ylabel(ylabel)
    low = float(y[ok].min()) if ok.any() else 0.0
    ax.set_ylim(min(0.0, 1.12 * low), 1.12 * top)
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(True, axis="y", alpha=0.3)
    return ax
