"""Figures of an evaluation: the files, titles naming the episodes, every controller visible."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ortho_gym.evaluation import plots
from ortho_gym.evaluation.results import Trace

ENV = "OrthoGym/GrindCylinder-v2"
CONTROLLERS = ("hybrid", "adaptive", "impedance")


def trace(controller: str, episode: int, offset_mm: float) -> Trace:
    """A helical arc of 1 s at 50 Hz, traced ``offset_mm`` off along z."""
    t = np.linspace(0.0, 1.0, 51)
    desired = np.column_stack([0.1 * np.sin(t), 0.1 * np.cos(t), 0.02 * t])
    tip = desired + np.array([0.0, 0.0, 1e-3 * offset_mm])
    force = np.full_like(t, 10.0)
    return Trace(
        env_id=ENV,
        controller=controller,
        episode=episode,
        trial=0,
        settle_time=0.1,
        time=t,
        tangential_error_mm=np.full_like(t, 0.1),
        normal_offset_mm=np.zeros_like(t),
        force_N=force,
        force_desired_N=force,
        force_error_N=np.full_like(t, 0.01),
        in_contact=np.ones_like(t),
        tip=tip,
        tip_desired=desired,
    )


def rows() -> list[dict[str, object]]:
    keys = [column for column, _, _ in plots.BAR_METRICS]
    return [
        {"controller": c, "episode": e, "trial": 0, "failure": None, **dict.fromkeys(keys, 1.0)}
        for c in CONTROLLERS
        for e in range(3)
    ]


@pytest.fixture
def figures(monkeypatch: pytest.MonkeyPatch) -> dict[str, Figure]:
    """The figures plot_env saves, by file name, caught before they are written."""
    caught: dict[str, Figure] = {}
    save = plots.save_figure

    def keep(fig: Figure, path: Path) -> Path:
        caught[Path(path).name] = fig
        return save(fig, path)

    monkeypatch.setattr(plots, "save_figure", keep)
    return caught


def titles(fig: Figure) -> str:
    return " ".join(ax.get_title() for ax in fig.axes)


def test_the_figures_exist_and_their_titles_say_which_episodes(
    tmp_path: Path, figures: dict[str, Figure]
) -> None:
    # hybrid and adaptive trace the same path (0.01 mm apart): the plot says so
    traces = [trace("hybrid", e, 0.0) for e in range(3)]
    traces += [trace("adaptive", 0, 0.01), trace("impedance", 0, 0.5)]
    written = plots.plot_env(tmp_path, ENV, rows(), traces, learning=set())
    assert {p.name for p in written} == {
        f"GrindCylinder-v2_{kind}.png" for kind in ("force", "tangential_error", "path", "metrics")
    }
    assert all(p.exists() and p.stat().st_size > 0 for p in written)
    for name in ("force", "tangential_error", "path"):
        assert "episode 0 of 3 of each controller" in titles(
            figures[f"GrindCylinder-v2_{name}.png"]
        )
    path_fig = figures["GrindCylinder-v2_path.png"]
    notes = " ".join(text.get_text() for ax in path_fig.axes for text in ax.texts)
    assert "hybrid and adaptive coincide within 0.05 mm" in notes
    assert "on the desired path within 0.05 mm: hybrid, adaptive" in notes
    assert "impedance 0.5 mm" in notes  # its largest distance from x_d


def test_every_controller_has_a_visible_line_of_its_own_style(
    tmp_path: Path, figures: dict[str, Figure]
) -> None:
    traces = [trace(c, 0, 0.0) for c in CONTROLLERS]  # all three on the same path
    plots.plot_path(tmp_path / "path.png", ENV, traces, set(), {}, episodes=1)
    path_ax = figures["path.png"].axes[0]
    lines = {line.get_label(): line for line in path_ax.get_lines()}
    styles = set()
    for name in CONTROLLERS:
        line: Line2D = lines[name]
        assert line.get_visible() and line.get_linewidth() > 0 and (line.get_alpha() or 1) > 0
        assert len(line.get_xdata()) == 51
        styles.add((line.get_color(), str(line.get_linestyle()), line.get_linewidth()))
    assert len(styles) == len(CONTROLLERS)
    # drawn widest first and underneath: a later (thinner) line is on top, never hidden
    order = [lines[name] for name in sorted(CONTROLLERS, key=lambda n: lines[n].get_zorder())]
    widths = [line.get_linewidth() for line in order]
    assert widths == sorted(widths, reverse=True)
    assert lines["desired path $x_d$"].get_zorder() > max(line.get_zorder() for line in order)


def test_episodes_title_names_a_learners_trials() -> None:
    shown = [trace("ilc", 0, 0.0), trace("ilc", 4, 0.0)]
    assert plots.episodes_title(shown, 5, {"ilc"}) == (
        "episodes 0, 4 of 5 of each controller (a learner: its first and last trial)"
    )
    assert plots.episodes_title(shown[:1], None, set()) == "episode 0 of each controller"
