"""The validation report: its pieces, and (slow) a quick regeneration end to end."""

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
    assert "| 1 | a holds | 1 | yes | [a.png](figures/a.png) |" in text
    assert "**no**" in text and "![b.png](figures/b.png)" in text


@pytest.mark.slow
def test_quick_report_is_written(tmp_path: Path) -> None:
    assert validation.main(["--quick", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "validation.md").read_text()
    assert text.count("| yes |") + text.count("| **no** |") >= 8
    for png in (tmp_path / "figures").glob("*.png"):
        assert png.stat().st_size > 10_000
