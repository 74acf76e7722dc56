"""The surface kernels compiled once and linked by name into the tick loops.

:func:`~ortho_gym.surfaces.compiled.tangent_plane_pose` (the proxy's pose, with the panel's
Newton) and :func:`~ortho_gym.surfaces.compiled.surface_grad_hess` (∇φ, ∇²φ, with the panel's
Hessian solves) are large functions: called as numba functions, each is compiled again into
every kernel that uses it (the six tick loops of :mod:`ortho_gym.envs.tick_loop`, the three
laws), which doubled the first-use compile time. Here each is a C callback (``numba.cfunc``,
cached on disk) registered with llvmlite under an ``ortho_gym_…`` symbol, and the kernels
call it by name, as they call PyBullet's C API (:mod:`ortho_gym.sim.bullet_capi`): one copy
of the machine code, the same arithmetic (no fast-math: inlined or called, the operations
and their rounding are the same; tested bit for bit with the Python surfaces).

The arrays passed must be C-contiguous float64 (the wrappers copy ``x``); an array handed
over as ``.ctypes`` stays alive until the call returns (numba's ctypes view holds its
reference).
"""

from __future__ import annotations

import numpy as np
from llvmlite import binding
from numba import carray, cfunc, njit, types

from ortho_gym.compile_notice import announce_first_compile
from ortho_gym.surfaces.compiled import surface_grad_hess, tangent_plane_pose
from ortho_gym.type_aliases import Array

announce_first_compile(__file__)  # before the callbacks below compile (first run only)

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}
_f64p = types.CPointer(types.float64)
_void = types.voidptr


@cfunc(types.intc(_f64p, _f64p, _f64p, _f64p), cache=True, error_model="numpy")
def _tangent_plane_pose_c(description, x, position, quaternion):  # type: ignore[no-untyped-def]
    found = tangent_plane_pose(
        carray(description, (6, 3)), carray(x, 3), carray(position, 3), carray(quaternion, 4)
    )
    return 1 if found else 0


@cfunc(types.intc(_f64p, _f64p, types.float64, _f64p, _f64p), cache=True, error_model="numpy")
def _surface_grad_hess_c(description, x, degenerate, grad, hess):  # type: ignore[no-untyped-def]
    found, g, h = surface_grad_hess(carray(description, (6, 3)), carray(x, 3), degenerate)
    out_grad, out_hess = carray(grad, 3), carray(hess, (3, 3))
    out_grad[:] = g
    out_hess[:, :] = h
    return 1 if found else 0


binding.add_symbol("ortho_gym_tangent_plane_pose", _tangent_plane_pose_c.address)
binding.add_symbol("ortho_gym_surface_grad_hess", _surface_grad_hess_c.address)
_pose = types.ExternalFunction(
    "ortho_gym_tangent_plane_pose", types.intc(_void, _void, _void, _void)
)
_grad_hess = types.ExternalFunction(
    "ortho_gym_surface_grad_hess", types.intc(_void, _void, types.float64, _void, _void)
)


@njit(**_JIT)
def linked_tangent_plane_pose(
    description: Array, x: Array, position: Array, quaternion: Array
) -> bool:
    """:func:`~ortho_gym.surfaces.compiled.tangent_plane_pose` through its one compiled copy
    (``description`` (6, 3), ``position`` and ``quaternion`` C-contiguous)."""
    point = np.empty(3)
    point[:] = x
    return _pose(description.ctypes, point.ctypes, position.ctypes, quaternion.ctypes) != 0


@njit(**_JIT)
def linked_surface_grad_hess(description: Array, x: Array, degenerate: float) -> tuple:
    """:func:`~ortho_gym.surfaces.compiled.surface_grad_hess` through its one compiled copy:
    (found, ∇φ, ∇²φ)."""
    point, grad, hess = np.empty(3), np.empty(3), np.empty((3, 3))
    point[:] = x
    found = _grad_hess(description.ctypes, point.ctypes, degenerate, grad.ctypes, hess.ctypes)
    return found != 0, grad, hess
