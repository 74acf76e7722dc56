"""Figures of an evaluation run (matplotlib, Agg canvas; no pyplot state is touched).

Per env id, :func:`plot_env` writes into the output directory:

* ``<env>_force.png``: measured normal force f(t) against the desired f_d(t), one line per
  controller, and |f − f_d| on a log scale below it;
* ``<env>_tangential_error.png``: tangential tracking error e_t(t);
* ``<env>_path.png``: the traced tip path against the desired one, projected onto the two
  principal axes of the desired path (so a path on a curved 3-D surface gives a planar view);
* ``<env>_learning.png`` (only with a learning controller such as ``ilc``): RMS errors
  against the trial, with the other controllers' means for reference;
* ``<env>_metrics.png``: bar chart of the episode metrics, mean with the 95 % CI.

The time plots use the recorded traces (the first episode of each controller and, for a
learning controller, its last trial too), and their titles say so; the learning curve and
bars use every row. In the path plot every controller keeps a visible line (its own dash
pattern and width, later ones on top) and paths that coincide are named in a note.
"""

from __future__ import annotations

import io
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ortho_gym.baselines.registry import controller_names
from ortho_gym.files import write_bytes_atomic

from .results import Trace, env_slug, statistic

#: Bar-chart metrics: column, title, unit.
BAR_METRICS: tuple[tuple[str, str, str], ...] = (
    ("rms_tangential_error_mm", "RMS tangential error", "mm"),
    ("max_tangential_error_mm", "max tangential error", "mm"),
    ("rms_force_error_N", "RMS force error", "N"),
    ("max_abs_force_error_N", "max |force error|", "N"),
    ("contact_ratio", "contact ratio", "fraction of ticks"),
    ("control_effort", "control effort, RMS ‖τ‖", "N·m"),
)

#: A metric whose values span more than this ratio is drawn on a log axis.
LOG_SPAN = 30.0
_PALETTE = (
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#ff7f0e",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#17becf",
    "#bcbd22",
    "#7f7f7f",
)
_DPI = 130


#: Colour of every learned residual policy (``<base>+residual``), apart from the analytic ones.
RESIDUAL_COLOR = "#6a0dad"


def controller_color(name: str) -> str:
    """A fixed colour per controller (by registration order), the same in every figure.

    A learned residual on top of a base controller (``"<base>+residual"``) is drawn in
    :data:`RESIDUAL_COLOR`, so it never shares its base's colour.
    """
    if name.endswith("+residual"):
        return RESIDUAL_COLOR
    names = controller_names()
    index = names.index(name) if name in names else len(names) + sum(map(ord, name))
    return _PALETTE[index % len(_PALETTE)]


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _outside_legend(fig: Figure, ax: Axes) -> None:
    """The legend of ``ax`` to the right of the figure (it never hides a line)."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside right upper", fontsize=8, frameon=False)


def save_figure(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as PNG to ``path`` atomically; returns the path."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=_DPI)
    write_bytes_atomic(Path(path), buffer.getvalue())
    return Path(path)


# ---------------------------------------------------------------------------- selection
def shown_traces(traces: Iterable[Trace], learning: set[str]) -> list[Trace]:
    """The traces of the time plots: each controller's first episode, a learner's last too."""
    by_controller: dict[str, list[Trace]] = {}
    for trace in traces:
        by_controller.setdefault(trace.controller, []).append(trace)
    order = {name: k for k, name in enumerate(controller_names())}
    shown = []
    for name in sorted(by_controller, key=lambda n: (order.get(n, len(order)), n)):
        episodes = sorted(by_controller[name], key=lambda t: t.episode)
        shown.append(episodes[0])
        if name in learning and len(episodes) > 1:
            shown.append(episodes[-1])
    return shown


def _label(trace: Trace, learning: set[str], failures: Mapping[tuple[str, int], str]) -> str:
    label = trace.controller
    if trace.controller in learning:
        label += f", trial {trace.trial}"
    failure = failures.get((trace.controller, trace.episode))
    if failure:
        label += f" (failed: {failure})"
    return label


def _style(trace: Trace, shown: Sequence[Trace], learning: set[str]) -> dict[str, Any]:
    """Line style: a learner's earlier trial is thin and dotted, its last trial solid."""
    style: dict[str, Any] = {"color": controller_color(trace.controller), "lw": 1.5}
    if trace.controller in learning:
        last = max(t.episode for t in shown if t.controller == trace.controller)
        if trace.episode != last:
            style.update(ls=":", lw=1.3, alpha=0.85)
    return style


def _mark_failure(ax: Axes, trace: Trace, y: np.ndarray, failed: bool, color: str) -> None:
    if failed and len(trace.time):
        ax.plot(trace.time[-1], y[-1], marker="x", ms=9, mew=2, color=color, ls="none")


def _settle_band(ax: Axes, traces: Sequence[Trace]) -> None:
    settle = max((t.settle_time for t in traces), default=0.0)
    if settle > 0:
        ax.axvspan(0.0, settle, color="0.85", alpha=0.6, lw=0, label="settling (not in metrics)")


# ---------------------------------------------------------------------------- time plots
def plot_force(
    path: Path,
    env_id: str,
    shown: Sequence[Trace],
    learning: set[str],
    failures: Mapping[tuple[str, int], str],
    episodes: int | None = None,
) -> Path:
    """Normal force against time with f_d, and |f − f_d| on a log axis; the title says which
    episodes (of ``episodes`` per controller when given)."""
    fig = _figure(11.0, 6.2)
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    _settle_band(top, shown)
    _settle_band(bottom, shown)
    reference = max(shown, key=lambda t: t.time[-1] if len(t.time) else 0.0)
    f_max = float(np.max(reference.force_desired_N)) if len(reference.time) else 1.0
    highest = 0.0
    for trace in shown:
        style = _style(trace, shown, learning)
        label = _label(trace, learning, failures)
        failed = (trace.controller, trace.episode) in failures
        top.plot(trace.time, trace.force_N, label=label, **style)
        _mark_failure(top, trace, trace.force_N, failed, style["color"])
        error = np.abs(trace.force_error_N)
        bottom.plot(trace.time, np.where(error > 0, error, np.nan), **style)
        _mark_failure(bottom, trace, error, failed, style["color"])
        highest = max(highest, float(np.nanmax(trace.force_N, initial=0.0)))
    top.plot(
        reference.time,
        reference.force_desired_N,
        color="black",
        ls=(0, (4, 3)),
        lw=1.2,
        zorder=5,
        label="desired $f_d$",
    )
    ceiling = max(1.5 * f_max, min(1.05 * highest, 3.0 * f_max))
    top.set_ylim(0.0, ceiling if ceiling > 0 else None)
    if highest > ceiling:
        top.text(
            0.99,
            0.97,
            f"clipped: peak {highest:.0f} N",
            transform=top.transAxes,
            ha="right",
            va="top",
            fontsize=8,
            color="0.3",
        )
    top.set_ylabel("normal force $f$ (N)")
    top.set_title(
        f"{env_id}: normal contact force against the desired profile\n"
        f"{episodes_title(shown, episodes, learning)}",
        fontsize=10,
    )
    _outside_legend(fig, top)
    top.grid(alpha=0.3)
    bottom.set_yscale("log")
    bottom.set_ylabel("force error $|f - f_d|$ (N)")
    bottom.set_xlabel("time $t$ (s)")
    bottom.grid(alpha=0.3)
    bottom.set_xlim(0.0, float(reference.time[-1]) if len(reference.time) else None)
    return save_figure(fig, path)


def plot_tangential_error(
    path: Path,
    env_id: str,
    shown: Sequence[Trace],
    learning: set[str],
    failures: Mapping[tuple[str, int], str],
    episodes: int | None = None,
) -> Path:
    """Tangential tracking error against time (log axis); the title says which episodes."""
    fig = _figure(11.0, 4.6)
    ax = fig.subplots()
    _settle_band(ax, shown)
    for trace in shown:
        style = _style(trace, shown, learning)
        error = np.asarray(trace.tangential_error_mm)
        ax.plot(
            trace.time,
            np.where(error > 0, error, np.nan),
            label=_label(trace, learning, failures),
            **style,
        )
        failed = (trace.controller, trace.episode) in failures
        _mark_failure(ax, trace, error, failed, style["color"])
    ax.set_yscale("log")
    ax.set_xlabel("time $t$ (s)")
    ax.set_ylabel("tangential error $\\|e_t\\|$ (mm)")
    ax.set_title(
        f"{env_id}: tangential tracking error (× = episode ended on a failure)\n"
        f"{episodes_title(shown, episodes, learning)}",
        fontsize=10,
    )
    ax.grid(alpha=0.3)
    ax.set_xlim(0.0, max((float(t.time[-1]) for t in shown if len(t.time)), default=1.0))
    _outside_legend(fig, ax)
    return save_figure(fig, path)


def principal_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centroid, 2×3 rows of the two principal directions) of an (N, 3) point set.

    The directions are signed so that the picture is the path seen from above (the plane's
    normal a₁ × a₂ has a non-negative world z component: every task surface faces up), with
    axis 1 pointing from the start of the path towards its end, so text reads left to right
    and nothing is mirrored.
    """
    points = np.asarray(points, dtype=float)
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    if vt.shape[0] < 3:  # fewer than three points: any two orthogonal directions
        return centre, np.eye(3)[:2]
    first, normal = vt[0], vt[2]
    if float((points[-1] - points[0]) @ first) < 0:
        first = -first
    if normal[2] < 0:
        normal = -normal
    second = np.cross(normal, first)
    return centre, np.vstack([first, second])


#: Dash patterns of the traced paths, one per controller in the order drawn (the first solid).
PATH_DASHES: tuple[Any, ...] = ("-", (0, (6, 2)), (0, (2, 2)), (0, (6, 2, 2, 2)), (0, (1, 1)))
#: Two traced paths closer than this everywhere (mm) are said to coincide in the path plot.
COINCIDE_MM = 0.05


def max_distance_mm(a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance (mm) between two paths sampled at the same steps (the shorter's
    length; +inf when either is empty)."""
    n = min(len(a), len(b))
    if n == 0:
        return math.inf
    return 1e3 * float(np.max(np.linalg.norm(np.asarray(a)[:n] - np.asarray(b)[:n], axis=1)))


def coincidences(shown: Sequence[Trace], labels: Sequence[str], tolerance_mm: float) -> list[str]:
    """Sentences naming the traced paths that coincide with the desired path or with each
    other within ``tolerance_mm`` everywhere."""
    notes = []
    on_desired = [
        label
        for trace, label in zip(shown, labels, strict=True)
        if max_distance_mm(trace.tip, trace.tip_desired) <= tolerance_mm
    ]
    if on_desired:
        notes.append(f"on the desired path within {tolerance_mm:g} mm: " + ", ".join(on_desired))
    for i, first in enumerate(shown):
        for j in range(i + 1, len(shown)):
            if max_distance_mm(first.tip, shown[j].tip) <= tolerance_mm:
                notes.append(f"{labels[i]} and {labels[j]} coincide within {tolerance_mm:g} mm")
    return notes


def episodes_title(shown: Sequence[Trace], episodes: int | None, learning: set[str]) -> str:
    """Which episodes the time plots show, e.g. ``"episode 0 of 5 of each controller"``."""
    numbers = sorted({t.episode for t in shown})
    listed = ", ".join(map(str, numbers))
    word = "episode" if len(numbers) == 1 else "episodes"
    total = f" of {episodes}" if episodes is not None else ""
    learner = (
        " (a learner: its first and last trial)" if learning & {t.controller for t in shown} else ""
    )
    return f"{word} {listed}{total} of each controller{learner}"


def distance_note(shown: Sequence[Trace], labels: Sequence[str]) -> str:
    """``"largest distance from x_d: hybrid 0.12 mm, …"``: how far each traced path strays."""
    parts = [
        f"{label} {max_distance_mm(trace.tip, trace.tip_desired):.2g} mm"
        for trace, label in zip(shown, labels, strict=True)
    ]
    return "largest distance from $x_d$: " + ", ".join(parts)


def plot_path(
    path: Path,
    env_id: str,
    shown: Sequence[Trace],
    learning: set[str],
    failures: Mapping[tuple[str, int], str],
    episodes: int | None = None,
) -> Path:
    """Traced tip paths against the desired one, on the desired path's principal plane.

    Every controller stays visible: each has its own dash pattern and width (the first drawn
    widest, underneath; the later ones thinner, on top), and paths that coincide within
    :data:`COINCIDE_MM` with the desired path or with each other are named in a note. The
    title says which episodes are drawn (of ``episodes`` per controller when given).
    """
    fig = _figure(9.5, 8.0)
    ax, below = fig.subplots(2, 1, height_ratios=(3, 1.2))
    reference = max(shown, key=lambda t: len(t.time))
    centre, axes = principal_axes(reference.tip_desired)
    desired = 1e3 * (reference.tip_desired - centre) @ axes.T
    ax.plot(
        desired[:, 0],
        desired[:, 1],
        color="black",
        ls=(0, (3, 3)),
        lw=1.0,
        label="desired path $x_d$",
        zorder=len(shown) + 4,
    )
    ax.plot(desired[0, 0], desired[0, 1], "o", color="black", ms=6, label="start", zorder=3)
    labels = [_label(trace, learning, failures) for trace in shown]
    count = len(shown)
    for k, (trace, label) in enumerate(zip(shown, labels, strict=True)):
        style = _style(trace, shown, learning)
        style["lw"] = 1.2 + 1.8 * (count - 1 - k) / max(count - 1, 1)  # widest first
        if style.get("ls") is None:
            style["ls"] = PATH_DASHES[k % len(PATH_DASHES)]
        traced = 1e3 * (trace.tip - centre) @ axes.T
        ax.plot(traced[:, 0], traced[:, 1], label=label, zorder=3 + k, **style)
        n = min(len(trace.tip), len(trace.tip_desired), len(trace.time))
        gap = 1e3 * np.linalg.norm(trace.tip[:n] - trace.tip_desired[:n], axis=1)
        below.plot(trace.time[:n], gap, zorder=3 + k, **style)
        if (trace.controller, trace.episode) in failures:
            ax.plot(traced[-1, 0], traced[-1, 1], "x", ms=9, mew=2, color=style["color"])
    notes = [distance_note(shown, labels), *coincidences(shown, labels, COINCIDE_MM)]
    if notes:
        ax.text(
            0.01,
            0.01,
            "\n".join(notes),
            transform=ax.transAxes,
            ha="left",
            va="bottom",
            fontsize=8,
            color="0.2",
            bbox={"facecolor": "white", "alpha": 0.8, "lw": 0},
            zorder=len(shown) + 10,
        )
    span = np.ptp(desired, axis=0)
    if span[1] >= 0.05 * max(span[0], 1e-9):
        ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("along principal axis 1 of the desired path (mm)")
    ax.set_ylabel("along principal axis 2 (mm)")
    ax.set_title(
        f"{env_id}: tool-tip path, traced against desired\n"
        f"{episodes_title(shown, episodes, learning)}; "
        "projected on the desired path's principal plane",
        fontsize=10,
    )
    ax.grid(alpha=0.3)
    below.set_xlabel("time $t$ (s)")
    below.set_ylabel("$\\|x - x_d\\|$ (mm)")
    below.set_title("distance of each traced path from the desired one", fontsize=9)
    below.grid(alpha=0.3)
    _outside_legend(fig, ax)
    return save_figure(fig, path)


# ---------------------------------------------------------------------------- row plots
def plot_learning(
    path: Path, env_id: str, rows: Sequence[Mapping[str, Any]], learning: set[str]
) -> Path:
    """RMS tangential and force errors against the trial for each learning controller."""
    fig = _figure(12.5, 4.6)
    axes = fig.subplots(1, 2)
    metrics = (
        ("rms_tangential_error_mm", "RMS tangential error (mm)"),
        ("rms_force_error_N", "RMS force error (N)"),
    )
    others = sorted({r["controller"] for r in rows} - learning, key=_order)
    for ax, (column, label) in zip(axes, metrics, strict=True):
        for name in sorted(learning, key=_order):
            own = sorted((r for r in rows if r["controller"] == name), key=lambda r: r["trial"])
            trials = [r["trial"] for r in own]
            values = [r[column] for r in own]
            ax.plot(trials, values, "o-", color=controller_color(name), lw=1.6, ms=4, label=name)
            failed = [(r["trial"], r[column]) for r in own if r["failure"]]
            if failed:
                ax.plot(
                    *zip(*failed, strict=True),
                    "x",
                    color="black",
                    ms=8,
                    mew=2,
                    label=f"{name}: failed trial",
                )
        for name in others:
            mean = statistic([r[column] for r in rows if r["controller"] == name]).mean
            if math.isfinite(mean) and mean > 0:
                ax.axhline(
                    mean,
                    color=controller_color(name),
                    ls="--",
                    lw=1.0,
                    alpha=0.8,
                    label=f"{name} (mean over episodes)",
                )
        ax.set_yscale("log")
        ax.set_xlabel("trial")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.xaxis.get_major_locator().set_params(integer=True)
    _outside_legend(fig, axes[0])
    fig.suptitle(f"{env_id}: error against trial (learning across episodes)")
    return save_figure(fig, path)


def _order(name: str) -> tuple[int, str]:
    names = controller_names()
    return (names.index(name) if name in names else len(names), name)


def plot_metrics(path: Path, env_id: str, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Bar chart of the episode metrics per controller: mean, 95 % CI bars, episode dots."""
    names = sorted({r["controller"] for r in rows}, key=_order)
    fig = _figure(12.0, 7.4)
    grid = fig.subplots(2, 3)
    x = np.arange(len(names))
    rng = np.random.default_rng(0)
    failed = {n: sum(1 for r in rows if r["controller"] == n and r["failure"]) for n in names}
    count = {n: sum(1 for r in rows if r["controller"] == n) for n in names}
    labels = [f"{n} ({failed[n]}/{count[n]} failed)" if failed[n] else n for n in names]
    for ax, (column, title, unit) in zip(grid.flat, BAR_METRICS, strict=True):
        values = {n: [float(r[column]) for r in rows if r["controller"] == n] for n in names}
        stats = [statistic(values[n]) for n in names]
        means = np.array([s.mean for s in stats])
        low = np.array([s.mean - s.ci95_low if s.n > 1 else 0.0 for s in stats])
        high = np.array([s.ci95_high - s.mean if s.n > 1 else 0.0 for s in stats])
        positive = [v for n in names for v in values[n] if v > 0 and math.isfinite(v)]
        log = bool(positive) and max(positive) / min(positive) > LOG_SPAN
        colors = [controller_color(n) for n in names]
        if not log:  # every metric is ≥ 0: do not draw the interval below zero
            low = np.minimum(low, np.nan_to_num(means))
        if column == "contact_ratio":  # a fraction: not above 1 either
            high = np.minimum(high, np.maximum(1.0 - np.nan_to_num(means), 0.0))
        ax.bar(
            x,
            np.nan_to_num(means),
            color=colors,
            alpha=0.75,
            width=0.65,
            yerr=np.vstack([low, high]),
            capsize=4,
            ecolor="black",
        )
        for k, name in enumerate(names):
            v = np.asarray(values[name])
            jitter = rng.uniform(-0.15, 0.15, v.size)
            ax.plot(k + jitter, v, ".", color="black", ms=4, alpha=0.6)
        if log:
            ax.set_yscale("log")
        ax.set_xticks(x, labels, rotation=35, ha="right", rotation_mode="anchor", fontsize=8)
        for tick, name in zip(ax.get_xticklabels(), names, strict=True):
            if failed[name]:
                tick.set_color("#b00000")
        ax.set_title(title, fontsize=10)
        ax.set_ylabel(f"{unit}" + (" (log)" if log else ""))
        ax.grid(axis="y", alpha=0.3)
    counts = sorted({len([r for r in rows if r["controller"] == n]) for n in names})
    n_text = ", ".join(map(str, counts))
    fig.suptitle(
        f"{env_id}: episode metrics per controller "
        f"(bar = mean, whisker = 95% CI of the mean, dots = episodes; n = {n_text})"
    )
    return save_figure(fig, path)


# ---------------------------------------------------------------------------- all of an env
def plot_env(
    out_dir: Path,
    env_id: str,
    rows: Sequence[Mapping[str, Any]],
    traces: Sequence[Trace],
    learning: set[str],
) -> list[Path]:
    """Every figure of ``env_id`` into ``out_dir``; returns the paths written."""
    out_dir = Path(out_dir)
    slug = env_slug(env_id)
    failures = {
        (str(r["controller"]), int(r["episode"])): str(r["failure"]) for r in rows if r["failure"]
    }
    written = []
    shown = shown_traces(traces, learning)
    episodes = len({int(r["episode"]) for r in rows}) or None
    if shown:
        written.append(
            plot_force(out_dir / f"{slug}_force.png", env_id, shown, learning, failures, episodes)
        )
        written.append(
            plot_tangential_error(
                out_dir / f"{slug}_tangential_error.png",
                env_id,
                shown,
                learning,
                failures,
                episodes,
            )
        )
        written.append(
            plot_path(out_dir / f"{slug}_path.png", env_id, shown, learning, failures, episodes)
        )
    learners = learning & {str(r["controller"]) for r in rows}
    if learners:
        written.append(plot_learning(out_dir / f"{slug}_learning.png", env_id, rows, learners))
    if rows:
        written.append(plot_metrics(out_dir / f"{slug}_metrics.png", env_id, rows))
    return written
