"""The iterative learning controller, eqs. (46)–(50): learning, memories, save/load, config.

The default run takes about 20 s (the learning test runs 8 trials of a 2.5 s PlanarCircle).
The acceptance runs of ``docs/ilc.md`` (30 trials of PlanarCircle-v2 and PolishSphere-v2 from
u₀ = 0, against ``hybrid``) are marked ``slow``: ``pytest -m slow tests/baselines/test_ilc.py
-s`` prints their per-trial figures (about 1.5 min).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401  (registers the environments)
from ortho_gym.baselines import make_config
from ortho_gym.baselines.ilc import LearningConfig, LearningController
from ortho_gym.ilc_curves import (
    TrialFigures,
    markdown_table,
    plot_learning_curve,
    trial_figures,
)

PLANAR = "OrthoGym/PlanarCircle-v2"
SPHERE = "OrthoGym/PolishSphere-v2"
#: A shortened PlanarCircle (s): 2 501 ticks, about 0.6 s of wall time per trial.
SHORT = 2.5


def _env(duration: float = SHORT, params: dict[str, object] | None = None) -> gym.Env:
    return gym.make(PLANAR, controller="ilc", controller_params=params or {}, duration=duration)


def _controller(env: gym.Env) -> LearningController:
    controller = env.unwrapped.controller  # type: ignore[attr-defined]
    assert isinstance(controller, LearningController)
    return controller


def _run(env: gym.Env, n_trials: int) -> list[TrialFigures]:
    return [trial_figures(env) for _ in range(n_trials)]


def _check_learning(figures: list[TrialFigures], settled_from: int) -> None:
    """≥ 10× fall of both errors, and no trial after ``settled_from`` 5 % worse than the last."""
    assert all(f.failure is None for f in figures), [f.failure for f in figures]
    assert [f.trial for f in figures] == list(range(len(figures)))
    for key in ("rms_tangential_error_mm", "rms_force_error_N"):
        values = np.array([getattr(f, key) for f in figures])
        assert values[-1] <= values[0] / 10.0, (key, values)
        ratios = values[settled_from + 1 :] / values[settled_from:-1]
        assert np.all(ratios <= 1.05), (key, ratios)


# ---------------------------------------------------------------------------- learning


def test_errors_fall_over_trials_on_planar_circle() -> None:
    env = _env()
    try:
        figures = _run(env, 8)
    finally:
        env.close()
    _check_learning(figures, settled_from=2)
    assert figures[-1].rms_tangential_error_mm < 1e-3  # 1 µm, from about 4 mm at trial 0


def test_first_trial_starts_from_empty_memories() -> None:
    env = _env()
    try:
        controller = _controller(env)
        assert controller.trial == 0
        assert not controller.torque_memory.any() and not controller.force_memory.any()
        assert controller.torque_memory.shape == (env.unwrapped.reference.n_ticks, 2)  # type: ignore[attr-defined]
    finally:
        env.close()


def test_memories_persist_across_reset_and_reset_learning_clears_them() -> None:
    env = _env()
    try:
        controller = _controller(env)
        _run(env, 2)
        assert controller.trial == 2
        learned = controller.torque_memory
        assert np.abs(learned).max() > 1.0  # the gravity torque (N·m) has been learned
        _, info = env.reset()
        assert info["trial"] == 2 and controller.trial == 2
        np.testing.assert_array_equal(controller.torque_memory, learned)
        _, info = env.reset(options={"reset_learning": True})
        assert info["trial"] == 0 and controller.trial == 0
        assert not controller.torque_memory.any() and not controller.force_memory.any()
        assert controller.history == []
    finally:
        env.close()


def test_a_partial_trial_updates_only_its_prefix_and_only_once() -> None:
    env = _env()
    try:
        controller = _controller(env)
        env.reset()
        for _ in range(10):  # 0.2 s of the 2.5 s trial
            env.step(np.zeros(2))
        env.reset()  # the env ends the unfinished trial: one update from 200 ticks
        assert controller.trial == 1
        record = controller.history[-1]
        assert record.trial == 0 and record.ticks == 200
        u = controller.torque_memory
        assert np.all(np.isfinite(u)) and np.abs(u[:200]).max() > 0.1
        assert np.abs(u[1000:]).max() < 1e-6 * np.abs(u[:200]).max()  # beyond the filter
        controller.end_episode()  # nothing recorded since: no second update
        assert controller.trial == 1
        np.testing.assert_array_equal(controller.torque_memory, u)
    finally:
        env.close()


def test_uses_no_dynamics_model_in_the_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    env = _env()
    try:
        model = env.unwrapped.model  # type: ignore[attr-defined]

        def forbidden(*args: object) -> None:
            raise AssertionError("the learning controller called a dynamics function")

        for name in (
            "mass_matrix", "coriolis_matrix", "gravity", "dynamics", "inverse_dynamics",
            "forward_dynamics", "regressor",
        ):  # fmt: skip
            monkeypatch.setattr(model, name, forbidden)
        figures = _run(env, 2)
        assert all(f.failure is None for f in figures)
    finally:
        env.close()


def test_diagnostics_are_finite_floats() -> None:
    env = _env()
    try:
        env.reset()
        _, _, _, _, info = env.step(np.zeros(2))
        for key in (
            "learned_force_Nm", "learned_torque_norm_Nm", "tangent_error_rad",
            "force_learning_signal_Nm",
        ):  # fmt: skip
            assert isinstance(info[key], float) and np.isfinite(info[key])
        assert info["trial"] == 0 and isinstance(info["trial"], int)
    finally:
        env.close()


ROBUST_CASES = [
    # id, shortened duration (s), trials. With the Euclidean outer projection
    # (update_projection="euclidean") GrindCylinder's trial 1 ended on the force limit at
    # 7 ms and WriteBoard's trials 1, 2 lost contact (at 0.49 s of the 3 s version).
    ("OrthoGym/GrindCylinder-v2", 1.5, 3),
    ("OrthoGym/WriteBoard-v2", 3.0, 3),
]


@pytest.mark.parametrize(("env_id", "duration", "n_trials"), ROBUST_CASES)
def test_no_failure_on_the_iiwa_cylinder_and_the_panda_board(
    env_id: str, duration: float, n_trials: int
) -> None:
    env = gym.make(env_id, controller="ilc", duration=duration)
    try:
        figures = _run(env, n_trials)
    finally:
        env.close()
    assert [f.failure for f in figures] == [None] * n_trials
    errors = [f.rms_tangential_error_mm for f in figures]
    assert errors[-1] < errors[0] / 3.0, errors


def test_update_projection_leaves_the_contact_force_alone() -> None:
    """The projected update u satisfies aᵀS⁻¹u = 0 (force-neutral for A = ω²S)."""
    env = gym.make("OrthoGym/WriteBoard-v2", controller="ilc", duration=1.0)
    try:
        controller = _controller(env)
        rng = np.random.default_rng(0)
        raw = rng.normal(size=(5, 7))
        normals = rng.normal(size=(5, 7))
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        out = controller._project_update(raw, normals)
        s_inv = np.linalg.inv(controller.inertia_scale)
        np.testing.assert_allclose(np.sum((normals @ s_inv) * out, axis=1), 0.0, atol=1e-12)
        # only a normal torque (along a) is removed
        removed = raw - out
        np.testing.assert_allclose(
            removed, normals * np.sum(normals * removed, axis=1, keepdims=True), atol=1e-12
        )
    finally:
        env.close()


# ---------------------------------------------------------------------------- save / load


def _trained(
    duration: float = SHORT, n_trials: int = 2, params: dict[str, object] | None = None
) -> gym.Env:
    env = _env(duration, params)
    _run(env, n_trials)
    return env


def test_save_load_round_trip(tmp_path) -> None:
    path = tmp_path / "memories" / "planar.npz"
    source = _trained()
    target = _env()
    try:
        _controller(source).save(path)
        assert [p.name for p in path.parent.iterdir()] == ["planar.npz"]  # no temp file left
        _controller(target).load(path)
        a, b = _controller(source), _controller(target)
        assert b.trial == a.trial == 2
        np.testing.assert_array_equal(b.torque_memory, a.torque_memory)
        np.testing.assert_array_equal(b.force_memory, a.force_memory)
    finally:
        source.close()
        target.close()


def test_loaded_memory_reproduces_the_next_trial(tmp_path) -> None:
    path = tmp_path / "planar.npz"
    source = _trained()
    target = _env()
    try:
        _controller(source).save(path)
        _controller(target).load(path)
        assert _controller(target).trial == 2  # (the env's own info["trial"] restarts at 0)
        a, b = trial_figures(source), trial_figures(target)
        assert b.rms_tangential_error_mm == pytest.approx(a.rms_tangential_error_mm, rel=1e-9)
        assert b.rms_force_error_N == pytest.approx(a.rms_force_error_N, rel=1e-9)
    finally:
        source.close()
        target.close()


def test_save_overwrites_atomically(tmp_path) -> None:
    path = tmp_path / "planar.npz"
    env = _trained(n_trials=1)
    try:
        controller = _controller(env)
        controller.save(path)
        trial_figures(env)
        controller.save(path)
        with np.load(path) as data:
            assert int(data["trial"]) == 2
            assert str(data["task_id"]) == controller.context.task_id
        assert sorted(p.name for p in tmp_path.iterdir()) == ["planar.npz"]
    finally:
        env.close()


def test_loading_a_memory_of_another_task_is_a_value_error(tmp_path) -> None:
    path = tmp_path / "planar.npz"
    source = _trained(n_trials=1)
    other_length = _env(duration=3.0)  # another task_id and n_ticks
    other_force = gym.make(  # same n_ticks, another task_id
        PLANAR, controller="ilc", duration=SHORT, force=12.0
    )
    try:
        _controller(source).save(path)
        with pytest.raises(ValueError, match="another task: its task_id"):
            _controller(other_length).load(path)
        with pytest.raises(ValueError, match="another task: its task_id"):
            _controller(other_force).load(path)
        assert _controller(other_force).trial == 0  # nothing was loaded
    finally:
        source.close()
        other_length.close()
        other_force.close()


def test_loading_a_memory_learned_with_other_gains_is_a_value_error(tmp_path) -> None:
    path = tmp_path / "planar.npz"
    source = _trained(n_trials=1)
    other = _env(params={"force_learning": 0.3})
    try:
        _controller(source).save(path)
        with pytest.raises(ValueError, match="other LearningConfig settings"):
            _controller(other).load(path)
    finally:
        source.close()
        other.close()


def test_loading_a_file_that_is_not_a_memory_is_a_value_error(tmp_path) -> None:
    env = _env()
    try:
        controller = _controller(env)
        junk = tmp_path / "junk.npz"
        np.savez(junk, something=np.zeros(3))
        with pytest.raises(ValueError, match="is not a learning memory"):
            controller.load(junk)
        text = tmp_path / "text.npz"
        text.write_text("not a numpy file")
        with pytest.raises(ValueError, match="cannot read a learning memory"):
            controller.load(text)
        with pytest.raises(ValueError, match="cannot read a learning memory"):
            controller.load(tmp_path / "missing.npz")
    finally:
        env.close()


def test_memory_file_resumes_learning_in_a_new_controller(tmp_path) -> None:
    path = str(tmp_path / "resume.npz")
    first = _trained(params={"memory_file": path})
    try:
        assert _controller(first).trial == 2
        second = _env(params={"memory_file": path})  # as another process would
        try:
            assert _controller(second).trial == 2
            np.testing.assert_array_equal(
                _controller(second).torque_memory, _controller(first).torque_memory
            )
            trial_figures(second)
            assert _controller(second).trial == 3
        finally:
            second.close()
        with np.load(path) as data:
            assert int(data["trial"]) == 3
    finally:
        first.close()


# ---------------------------------------------------------------------------- config


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("bandwidth", 0.0, "bandwidth must be > 0"),
        ("bandwidth", float("nan"), "bandwidth must be finite"),
        ("damping_ratio", -1.0, "damping_ratio must be > 0"),
        ("velocity_learning", 1.5, r"velocity_learning must be in \[0, 1\]"),
        ("position_learning", -0.1, "position_learning must be ≥ 0"),
        ("force_learning", 2.0, r"force_learning must be in \[0, 2\)"),
        ("impulse_feedback", -1.0, "impulse_feedback must be ≥ 0"),
        ("filter_cutoff", float("inf"), "filter_cutoff must be finite"),
        ("filter_order", 0, r"filter_order must be in \[1, 8\]"),
        ("filter_order", 2.0, "filter_order must be an int"),
        ("forgetting", 1.0, r"forgetting must be in \[0, 1\)"),
        ("lead", -1, "lead must be ≥ 0"),
        ("lead", True, "lead must be an int"),
        ("force_feedforward", 1, "force_feedforward must be a bool"),
        ("force_direction", "up", "force_direction must be one of"),
        ("tangent_error", "cartesian", "tangent_error must be one of"),
        ("update_projection", "oblique", "update_projection must be one of"),
        ("memory_file", 3, "memory_file must be a path string or None"),
    ],
)
def test_config_rejects_bad_values(field: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        LearningConfig(**{field: value})  # type: ignore[arg-type]


def test_registry_builds_the_config_by_name() -> None:
    config = make_config("ilc", {"force_learning": 0.3, "lead": 0})
    assert isinstance(config, LearningConfig)
    assert config.force_learning == 0.3 and config.lead == 0
    with pytest.raises(ValueError, match="unknown parameter"):
        make_config("ilc", {"learning_rate": 1.0})


def test_filter_cutoff_above_nyquist_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="Nyquist"):
        _env(params={"filter_cutoff": 600.0})


@pytest.mark.parametrize("shaping", ["full", "diagonal"])
def test_gains_are_shaped_by_the_nominal_inertia(shaping: str) -> None:
    env = gym.make(
        SPHERE, controller="ilc", duration=2.0, controller_params={"inertia_shaping": shaping}
    )
    try:
        controller = _controller(env)
        model = env.unwrapped.model  # type: ignore[attr-defined]
        h = model.mass_matrix(model.home)
        s = h if shaping == "full" else np.diag(np.diag(h))
        cfg = controller.config
        np.testing.assert_allclose(controller.stiffness, cfg.bandwidth**2 * s)
        np.testing.assert_allclose(controller.damping, 2 * cfg.damping_ratio * cfg.bandwidth * s)
        assert h[-1, -1] < 2e-3  # the iiwa wrist: the reason for the shaping
        # every mode at home: B₁Δt/H = 2ζωΔt/μ stays inside the explicit limit 2
        rates = np.linalg.eigvals(np.linalg.solve(h, controller.damping)).real
        limit = 0.25 if shaping == "full" else 2.0
        assert np.max(rates) * controller.context.time_step < limit
    finally:
        env.close()


# ---------------------------------------------------------------------------- plots


def test_plot_learning_curve_writes_a_png(tmp_path) -> None:
    path = plot_learning_curve(
        [0, 1, 2], [3.0, 0.3, 0.03], [1.0, 0.5, 0.25], tmp_path / "fig" / "curve.png",
        hybrid=(0.067, 0.07), title="test",
    )  # fmt: skip
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in path.parent.iterdir()) == ["curve.png"]
    with pytest.raises(ValueError, match="one length"):
        plot_learning_curve([0, 1], [1.0], [1.0, 2.0], tmp_path / "bad.png")
    table = markdown_table([TrialFigures(0, 1.0, 2.0, None)])
    assert "| 0 | 1.000e+00 | 2.000e+00 |  |" in table


# ---------------------------------------------------------------------------- acceptance


def _acceptance(env_id: str) -> None:
    from ortho_gym.ilc_curves import run_hybrid, run_trials

    figures = run_trials(env_id, 30)
    hybrid = run_hybrid(env_id)
    print(f"\n{env_id}\n{markdown_table(figures)}")
    print(f"hybrid: {hybrid.rms_tangential_error_mm:.3e} mm, {hybrid.rms_force_error_N:.3e} N")
    _check_learning(figures, settled_from=3)
    assert figures[-1].rms_tangential_error_mm <= 3.0 * hybrid.rms_tangential_error_mm
    assert figures[-1].rms_force_error_N <= 3.0 * hybrid.rms_force_error_N


def test_errors_fall_over_four_trials_on_polish_sphere() -> None:
    """Reduced form of the 30-trial acceptance run: 4 trials of PolishSphere-v2 from u₀ = 0.

    Measured: RMS e_t 5.10 → 0.858 → 0.104 → 0.0082 mm, RMS Δf 0.566 → 0.238 → 0.163 →
    0.0948 N (about 11 s).
    """
    from ortho_gym.ilc_curves import run_trials

    figures = run_trials(SPHERE, 4)
    assert all(f.failure is None for f in figures), [f.failure for f in figures]
    for key, last in (("rms_tangential_error_mm", 0.0082), ("rms_force_error_N", 0.0948)):
        values = [getattr(f, key) for f in figures]
        assert np.all(np.diff(values) < 0), (key, values)
        assert values[-1] < 3 * last, (key, values)
    assert figures[0].rms_tangential_error_mm > 2.0  # the first trial has much to learn


@pytest.mark.slow
def test_acceptance_planar_circle() -> None:
    _acceptance(PLANAR)


@pytest.mark.slow
def test_acceptance_polish_sphere() -> None:
    _acceptance(SPHERE)


# ---------------------------------------------------------------------------- lead δ
def _memories_after_a_partial_trial(lead: int) -> tuple[np.ndarray, np.ndarray]:
    """(u₁, σ₁) after 200 ticks of trial 0 (empty memories, no filter, the given lead δ)."""
    env = _env(params={"lead": lead, "filter_cutoff": 0.0})
    try:
        controller = _controller(env)
        env.reset(seed=1)
        for _ in range(10):  # 200 ticks
            env.step(np.zeros(2))
        env.reset(seed=1)  # ends trial 0: one update from its 200 ticks
        return controller.torque_memory.copy(), controller.force_memory.copy()
    finally:
        env.close()


def test_the_update_at_tick_t_uses_the_errors_recorded_at_t_plus_lead() -> None:
    """u₁(t) = u₁⁽δ=0⁾(t + δ): the learning signal is read δ ticks ahead, never behind.

    Trial 0 runs on empty memories, so it is the same trial for every δ; only the update
    differs. The last δ recorded ticks hold the last recorded value; later ticks stay zero.
    """
    delta, ticks = 3, 200
    u0, s0 = _memories_after_a_partial_trial(0)
    u, s = _memories_after_a_partial_trial(delta)
    assert np.abs(u0[:ticks]).max() > 0.1 and np.abs(s0[:ticks]).max() > 0.0
    assert np.abs(np.diff(u0[:ticks], axis=0)).max() > 0.0  # a shift is visible
    np.testing.assert_allclose(u[: ticks - delta], u0[delta:ticks], rtol=0, atol=1e-12)
    np.testing.assert_allclose(s[: ticks - delta], s0[delta:ticks], rtol=0, atol=1e-12)
    np.testing.assert_allclose(u[ticks - delta : ticks], np.repeat(u0[ticks - 1 : ticks], delta, 0))
    np.testing.assert_allclose(s[ticks - delta : ticks], s0[ticks - 1])
    assert not u[ticks:].any() and not s[ticks:].any()


# ---------------------------------------------------------------------------- mutation-found
def test_euclidean_update_projection_removes_the_normal_share() -> None:
    """``update_projection="euclidean"``: J_φ u = 0 row by row, only a normal torque removed."""
    env = _env(params={"update_projection": "euclidean"})
    try:
        controller = _controller(env)
        rng = np.random.default_rng(1)
        raw = rng.normal(size=(6, 2))
        normals = rng.normal(size=(6, 2))
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        out = controller._project_update(raw, normals)
        np.testing.assert_allclose(np.sum(normals * out, axis=1), 0.0, atol=1e-12)
        removed = raw - out
        np.testing.assert_allclose(removed, normals * np.sum(normals * raw, axis=1)[:, None])
    finally:
        env.close()


def test_q_filter_needs_more_ticks_than_its_padding() -> None:
    """filtfilt pads 3(2·sections + 1) ticks: order 8 (4 sections) needs more than 27."""
    short = {"duration": 0.2, "time_step": 0.01, "policy_rate": 50.0}  # 21 ticks
    with pytest.raises(ValueError, match=r"21 ticks is too short .*needs more than 27"):
        gym.make(PLANAR, controller="ilc", controller_params={"filter_order": 8}, **short)
    env = gym.make(PLANAR, controller="ilc", controller_params={"filter_order": 4}, **short)
    env.close()  # 2 sections: 15 ticks of padding fit


def test_trial_record_holds_the_rms_of_the_recorded_signals() -> None:
    """history[k]: RMS over the trial's ticks of ‖PΔq‖ and of the force learning signal."""
    env = gym.make(PLANAR, controller="ilc", duration=0.3, policy_rate=1000.0)
    try:
        controller = _controller(env)
        tangent, force = [], []
        compute = controller.compute

        def recording(state, reference):
            torque = compute(state, reference)
            tangent.append(controller.diagnostics()["tangent_error_rad"])
            force.append(controller.diagnostics()["force_learning_signal_Nm"])
            return torque

        controller.compute = recording
        env.reset(seed=2)
        done = False
        while not done:
            *_, terminated, truncated, _ = env.step(np.zeros(2))
            done = terminated or truncated
        record = controller.history[-1]
        assert record.ticks == len(tangent) == 300
        assert record.rms_tangent_error == pytest.approx(np.sqrt(np.mean(np.square(tangent))))
        assert record.rms_force_signal == pytest.approx(np.sqrt(np.mean(np.square(force))))
        assert np.ptp(force) > 0.0 and np.ptp(tangent) > 0.0
    finally:
        env.close()


def test_loading_a_memory_of_a_robot_with_another_inertia_shape_names_it(tmp_path) -> None:
    env = _trained(n_trials=1)
    path = tmp_path / "memory.npz"
    try:
        controller = _controller(env)
        controller.save(path)
        data = dict(np.load(path))
        data["inertia_scale"] = np.eye(7)  # another robot's S, of another shape
        np.savez(path, **data)
        with pytest.raises(ValueError, match="other inertias"):
            controller.load(path)
    finally:
        env.close()
