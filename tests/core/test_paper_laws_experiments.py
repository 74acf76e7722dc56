"""The helpers of ``ortho_gym.paper_laws``: decay-rate fit, fit window, band growth."""

from __future__ import annotations

import numpy as np
import pytest

from ortho_gym.paper_laws import LearningFigures, band_growth, decay_rate, fit_window


def test_decay_rate_recovers_an_exponential_and_the_window_stops_at_the_floor() -> None:
    t = np.linspace(0.0, 4.0, 4001)
    v = 2.0 * np.exp(-3.0 * t) + 1e-12  # decays 10⁻⁴ by t ≈ 3.1 s, then a floor
    window = fit_window(t, v)
    assert window[0] == 0.05
    assert window[1] == pytest.approx(0.05 + np.log(1e4) / 3.0, abs=2e-3)
    assert decay_rate(t, v, window) == pytest.approx(3.0, rel=1e-6)
    assert np.isnan(decay_rate(t, -v, window))  # no positive values to fit


def test_band_growth_is_the_per_trial_amplitude_factor() -> None:
    freqs = np.linspace(0.0, 100.0, 101)
    growth = np.where(freqs >= 50.0, 1.2, 0.9)
    spectra = np.array([growth**k for k in range(11)])
    figures = LearningFigures(
        env_id="x", params={}, rms_tangential_mm=np.ones(11), rms_force_n=np.ones(11),
        rms_velocity=np.ones(11), force_signal=np.ones(11), failures=[None] * 11, frequencies=freqs,
        update_spectra=spectra, force_spectra=spectra,
    )  # fmt: skip
    low, high = band_growth(figures, (0, 10), ((0.0, 50.0), (50.0, 101.0)))
    assert low == pytest.approx(0.9, rel=1e-12)
    assert high == pytest.approx(1.2, rel=1e-12)
