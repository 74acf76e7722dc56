"""The compiled per-tick kernels give the numpy code's values bit for bit.

Bit-identical, not merely close: one ulp of torque grows through the contact solver to ~1e-9 of
a trajectory within 0.4 s (measured), the tolerance of the golden tests.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ortho_gym.constraint import Gains, TickDecomposition, decompose, decompose_tick
from ortho_gym.kernels import hybrid_torque, oblique_tangent_error
from ortho_gym.robot.model import RobotModel
from ortho_gym.robot.spec import make_robot_spec

FIELDS = (
    "normal",
    "normal_norm",
    "normal_dot",
    "projector",
    "projector_dot",
    "delta_q",
    "delta_dq",
    "delta_impulse",
    "delta_force",
    "nominal_velocity",
    "nominal_acceleration",
    "residual",
    "residual_tangent",
    "residual_normal",
)


@pytest.fixture(scope="module", params=["planar2", "iiwa7", "panda"])
def model(request: pytest.FixtureRequest) -> RobotModel:
    return RobotModel(make_robot_spec(request.param))


def _inputs(model: RobotModel, rng: np.random.Generator) -> dict:
    n = model.n
    q = model.home + 0.2 * rng.standard_normal(n)
    dq = rng.standard_normal(n)
    terms = model.tick_terms(q, dq)
    grad = rng.standard_normal(3)
    hess = rng.standard_normal((3, 3))
    return {
        "grad": grad / np.linalg.norm(grad),
        "hess": hess + hess.T,
        "jacobian": terms.jacobian,
        "jacobian_dot": terms.jacobian_dot,
        "q": q,
        "dq": dq,
        "impulse": float(rng.normal()),
        "force": float(rng.normal()),
        "q_d": q + 0.01 * rng.standard_normal(n),
        "dq_d": dq + 0.1 * rng.standard_normal(n),
        "ddq_d": rng.standard_normal(n),
        "impulse_d": float(rng.normal()),
        "force_d": float(rng.normal()),
        "gains": Gains(alpha=float(rng.uniform(1, 30)), beta=float(rng.uniform(0, 0.1))),
    }


def test_decompose_tick_equals_decompose_bit_for_bit(model: RobotModel) -> None:
    rng = np.random.default_rng(3)
    for _ in range(30):
        inputs = _inputs(model, rng)
        fast = decompose_tick(**inputs)
        assert isinstance(fast, TickDecomposition)
        slow = decompose(**inputs)
        full = fast.full()
        for field in FIELDS:
            np.testing.assert_array_equal(getattr(full, field), getattr(slow, field), field)


def test_decompose_tick_rejects_an_undefined_normal(model: RobotModel) -> None:
    inputs = _inputs(model, np.random.default_rng(4))
    inputs["jacobian"] = np.zeros_like(inputs["jacobian"])
    with pytest.raises(ValueError, match="joint-space normal undefined"):
        decompose_tick(**inputs)


def test_hybrid_torque_equals_the_numpy_law_bit_for_bit(model: RobotModel) -> None:
    rng = np.random.default_rng(5)
    n = model.n
    for friction in (0.0, 3.0):
        for _ in range(20):
            q, dq = model.home + 0.2 * rng.standard_normal(n), rng.standard_normal(n)
            t = model.tick_terms(q, dq)
            normal, dq_r, ddq_r, s = (rng.standard_normal(n) for _ in range(4))
            force_term, shaping = float(rng.normal()), 20.0
            u, s_h_s = hybrid_torque(
                t.mass_matrix,
                t.coriolis_matrix,
                t.gravity,
                model.damping,
                normal,
                dq_r,
                ddq_r,
                s,
                force_term,
                shaping,
                friction,
                t.jacobian,
            )
            h, jac = t.mass_matrix, t.jacobian
            expected = (
                h @ ddq_r
                + t.coriolis_matrix @ dq_r
                + model.damping * dq_r
                + t.gravity
                - normal * force_term
                - shaping * (h @ s)
            )
            if friction:
                expected = expected + friction * (jac.T @ (jac @ dq_r))
            np.testing.assert_array_equal(u, expected)
            assert s_h_s == float(s @ h @ s)


def test_oblique_tangent_error_equals_the_matrix_form(model: RobotModel) -> None:
    rng = np.random.default_rng(6)
    n = model.n
    for _ in range(20):
        jac = model.tip_jacobian(model.home + 0.2 * rng.standard_normal(n))
        tip_normal = rng.standard_normal(3)
        normal, delta = rng.standard_normal(n), rng.standard_normal(n)
        w = np.linalg.lstsq(jac, tip_normal, rcond=None)[0]
        projector = np.eye(n) - np.outer(w / float(normal @ w), normal)
        np.testing.assert_array_equal(
            oblique_tangent_error(jac, tip_normal, normal, delta), projector @ delta
        )


def test_a_compiled_kernel_is_cached_on_disk_for_the_next_process(tmp_path: Path) -> None:
    """cache=True: the first process compiles and writes the cache, the next one loads it."""
    script = (
        "import numpy as np\n"
        "from ortho_gym.surfaces.compiled import sphere_grad_hess\n"
        "g, h, rho = sphere_grad_hess(np.eye(3), np.zeros(3), np.array([0.0, 0.0, 2.0]))\n"
        "assert rho == 2.0 and g[2] == 1.0\n"
        "print(sum(sphere_grad_hess.stats.cache_hits.values()))\n"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    runs = [
        subprocess.run(
            [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
        )
        for _ in range(2)
    ]
    assert list(tmp_path.rglob("*sphere_grad_hess*.nbi")), "no cache index written"
    hits = [int(r.stdout.strip()) for r in runs]
    assert hits == [0, 1], hits
