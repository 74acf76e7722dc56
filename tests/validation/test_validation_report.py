"""The validation report: its pieces, the exit status, and the quick report end to end.

The quick report runs in the default run (about 1 min): every claim must hold in it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ortho_gym import validation


def test_fitted_rate_recovers_an_exponential() -> None:
    t = np.linspace(0.0, 2.0, 2001)
    v = 3.0 * np.exp(-25.0 * t) + 1e-12
    assert validation.fitted_rate(t, v) == pytest.approx(25.0, rel=1e-3)


def test_render_marks_failed_claims() -> None:
    claims = [
        validation.Claim("a holds", "1", True, "a.png"),
        validation.Claim("b fails", "2", False, "b.png"),
    ]
    text = validation.render(claims, 1.0, quick=True)
    assert "| 1 | a holds | — | — | — | — | — | 1 | holds | [a.png](figures/a.png) |" in text
    assert "**does not hold**" in text and "![b.png](figures/b.png)" in text


#: Claims of the report: decay, Δf → 0, eq. (31) ×2, joint space, eq. (26), α scan, β = 0,
#: passivity, basin, adaptive ×2, learning ×2, Raibert-Craig.
N_CLAIMS = 15


def _table_rows(text: str) -> list[list[str]]:
    """The cells of the claims table (rows that start with a claim number)."""
    rows = [line.strip("|").split(" | ") for line in text.splitlines() if line.startswith("| ")]
    return [[cell.strip() for cell in row] for row in rows if row[0].strip().isdigit()]


def test_main_exits_non_zero_when_a_claim_fails(tmp_path: Path, monkeypatch) -> None:
    def holds(figures: Path, quick: bool) -> list[validation.Claim]:
        return [validation.Claim("holds", "1", True, "a.png")]

    def fails(figures: Path, quick: bool) -> list[validation.Claim]:
        return [validation.Claim("fails", "2", False, "b.png")]

    monkeypatch.setattr(validation, "EXPERIMENTS", (holds,))
    assert validation.main(["--quick", "--out", str(tmp_path / "ok")]) == 0
    monkeypatch.setattr(validation, "EXPERIMENTS", (holds, fails))
    assert validation.main(["--quick", "--out", str(tmp_path / "bad")]) == 1
    rows = _table_rows((tmp_path / "bad" / "validation.md").read_text())
    assert [(r[1], r[8]) for r in rows] == [("holds", "holds"), ("fails", "**does not hold**")]


def test_quick_report_holds_every_claim(tmp_path: Path) -> None:
    status = validation.main(["--quick", "--out", str(tmp_path)])
    text = (tmp_path / "validation.md").read_text()
    rows = _table_rows(text)
    assert len(rows) == N_CLAIMS, text
    failing = [  # "—": a row reported without a verdict (eq. (31) from Δq(0) = 0)
        f"{r[1]}: {r[5]} | {r[7]}"
        for r in rows
        if r[8] not in ("holds", "—") or r[6] == "**does not hold**"
    ]
    assert sum(r[8] == "—" for r in rows) == 1
    assert not failing, "\n".join(failing)
    assert status == 0
    figures = sorted((tmp_path / "figures").glob("*.png"))
    assert len(figures) == 11
    for png in figures:
        assert png.stat().st_size > 10_000
