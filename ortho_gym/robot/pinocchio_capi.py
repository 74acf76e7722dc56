"""Pinocchio's algorithms from compiled code: a tick's model terms without Python calls.

Each ``pinocchio`` call from Python converts its arguments (eigenpy), runs the C++ algorithm
and copies its result into a new numpy array; for the per-tick terms of a controller (x, J_x,
J̇_x, H, C, g, the regressors) the calls' Python side costs about as much as the algorithms.
The kernels here call the same C++ functions of ``libpinocchio_default`` (the library the
``pin`` wheel's bindings use) on the same ``Model`` and ``Data`` objects, so every value is
the bindings' bit for bit (the same machine code on the same inputs; tested element by
element against the Python calls on every robot).

How the functions are reached
-----------------------------
The algorithms are C++ templates instantiated in ``libpinocchio_default.so``, which exports
them (weak symbols) under their mangled names (:data:`SYMBOLS`, of Pinocchio 4.1's
instantiations). They are linked by name into the numba kernels (``ortho_gym_pin_…``
symbols registered with llvmlite), so the machine code numba caches on disk finds them
again in every process, as :mod:`ortho_gym.sim.bullet_capi` does for PyBullet. A C++
reference is a pointer in the calling convention, so the kernels pass:

* the ``Model`` and ``Data`` objects' addresses: a boost.python instance holds its C++
  object in a ``value_holder`` (vtable, next holder, then the object) or, made by a Python
  constructor, a ``pointer_holder`` of a ``unique_ptr`` to it; the holder's address is the
  instance's ``objects`` field and its kind the name of its C++ type (:func:`handles`
  checks the result: the model's sizes, and that ``crba`` writes the ``M`` the bindings
  expose);
* vectors as Eigen headers in an int64 buffer: (data pointer, size), the layout of a
  ``VectorXd`` and of a ``Ref<const VectorXd>`` as far as the callee reads it; a (6, n)
  Jacobian as (data pointer, n), column-major;
* results as Eigen headers read back: a ``MatrixXd`` is (data pointer, rows, cols),
  column-major; an ``SE3`` is R (column-major) then p.

When anything does not match (another Pinocchio, another platform, a holder of another
kind), :func:`handles` returns ``None`` with the reason and the callers keep the Python calls;
``ORTHO_GYM_PINOCCHIO_CAPI=0`` in the environment forces that (the same values, slower).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from llvmlite import binding
from numba import njit, types

from ortho_gym.type_aliases import Array

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}

#: The mangled names of the instantiations called (Pinocchio 4.1, ``JointCollectionDefault``,
#: double, options 0), by the short name the kernels link them as.
SYMBOLS = {
    # const MatrixXs& crba(model, data, const MatrixBase<Ref<const VectorXd>>& q, Convention)
    "crba": "_ZN9pinocchio4crbaIdLi0ENS_25JointCollectionDefaultTplEN5Eigen3RefIKNS2_6MatrixIdLin1"
    "ELi1ELi0ELin1ELi1EEELi0ENS2_11InnerStrideILi1EEEEEEERKNS_7DataTplIT_XT0_ET1_E8MatrixXsERKNS_"
    "8ModelTplISB_XT0_ESC_EERSD_RKNS2_10MatrixBaseIT2_EENS_10ConventionE",
    # const MatrixXs& impl::computeCoriolisMatrix(model, data, Ref q, Ref v)
    "coriolis": "_ZN9pinocchio4impl21computeCoriolisMatrixIdLi0ENS_25JointCollectionDefaultTplEN"
    "5Eigen3RefIKNS3_6MatrixIdLin1ELi1ELi0ELin1ELi1EEELi0ENS3_11InnerStrideILi1EEEEESA_EERKNS_7DataTp"
    "lIT_XT0_ET1_E8MatrixXsERKNS_8ModelTplISC_XT0_ESD_EERSE_RKNS3_10MatrixBaseIT2_EERKNSN_IT3_EE",
    # const VectorXs& impl::computeGeneralizedGravity(model, data, Ref q)
    "gravity": "_ZN9pinocchio4impl25computeGeneralizedGravityIdLi0ENS_25JointCollectionDefaultTplEN"
    "5Eigen3RefIKNS3_6MatrixIdLin1ELi1ELi0ELin1ELi1EEELi0ENS3_11InnerStrideILi1EEEEEEERKNS_7DataT"
    "plIT_XT0_ET1_E17TangentVectorTypeERKNS_8ModelTplISC_XT0_ESD_EERSE_RKNS3_10MatrixBaseIT2_EE",
    # const Matrix6x& impl::computeJointJacobiansTimeVariation(model, data, Ref q, Ref v)
    "jacobians_time_variation": "_ZN9pinocchio4impl34computeJointJacobiansTimeVariationIdLi0ENS_25J"
    "ointCollectionDefaultTplEN5Eigen3RefIKNS3_6MatrixIdLin1ELi1ELi0ELin1ELi1EEELi0ENS3_11InnerSt"
    "rideILi1EEEEESA_EERKNS_7DataTplIT_XT0_ET1_E8Matrix6xERKNS_8ModelTplISC_XT0_ESD_EERSE_RKNS3_1"
    "0MatrixBaseIT2_EERKNSN_IT3_EE",
    # const SE3& updateFramePlacement(model, data, FrameIndex)
    "frame_placement": "_ZN9pinocchio20updateFramePlacementIdLi0ENS_25JointCollectionDefaultTplEEER"
    "KNS_7DataTplIT_XT0_ET1_E3SE3ERKNS_8ModelTplIS3_XT0_ES4_EERS5_m",
    # void getFrameJacobian(model, data, FrameIndex, ReferenceFrame, const MatrixBase<Matrix6x>&)
    "frame_jacobian": "_ZN9pinocchio16getFrameJacobianIdLi0ENS_25JointCollectionDefaultTplEN5Eigen6"
    "MatrixIdLi6ELin1ELi0ELi6ELin1EEEEEvRKNS_8ModelTplIT_XT0_ET1_EERNS_7DataTplIS6_XT0_ES7_EEmNS_"
    "14ReferenceFrameERKNS2_10MatrixBaseIT2_EE",
    # void getFrameJacobianTimeVariation(model, data, FrameIndex, ReferenceFrame, Matrix6x&)
    "frame_jacobian_time_variation": "_ZN9pinocchio29getFrameJacobianTimeVariationIdLi0ENS_25JointC"
    "ollectionDefaultTplEN5Eigen6MatrixIdLi6ELin1ELi0ELi6ELin1EEEEEvRKNS_8ModelTplIT_XT0_ET1_EERN"
    "S_7DataTplIS6_XT0_ES7_EEmNS_14ReferenceFrameERKNS2_10MatrixBaseIT2_EE",
    # MatrixXs& computeJointTorqueRegressor(model, data, const MatrixBase<VectorXd>& q, v, a)
    "torque_regressor": "_ZN9pinocchio27computeJointTorqueRegressorIdLi0ENS_25JointCollectionDefau"
    "ltTplEN5Eigen6MatrixIdLin1ELi1ELi0ELin1ELi1EEES4_S4_EERNS_7DataTplIT_XT0_ET1_E8MatrixXsERKNS"
    "_8ModelTplIS6_XT0_ES7_EERS8_RKNS2_10MatrixBaseIT2_EERKNSG_IT3_EERKNSG_IT4_EE",
}

#: ``pinocchio::Convention::LOCAL``, the bindings' default for ``crba``.
CONVENTION_LOCAL = 1
#: ``pinocchio::ReferenceFrame::LOCAL_WORLD_ALIGNED``.
LOCAL_WORLD_ALIGNED = int(pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
#: Bytes from a boost.python instance to its ``objects`` (first holder) field: the variable
#: object header (24), then ``dict`` and ``weakrefs``.
_HOLDER_FIELD = 40
#: Bytes from a ``value_holder`` to the object it holds (vtable and next-holder pointers).
_HELD_OFFSET = 16


class Handles(NamedTuple):
    """The C++ addresses of a model's ``Model`` and ``Data`` (ints), valid while the Python
    objects live, and the tip frame's index."""

    model: int
    data: int
    frame: int


@functools.cache
def _library() -> tuple[ctypes.CDLL | None, dict[str, int], str]:
    """(``libpinocchio_default`` as loaded by the bindings, the addresses of
    :data:`SYMBOLS`, why not)."""
    if os.name != "posix" or not os.path.exists("/proc/self/maps"):
        return None, {}, "no /proc/self/maps to find libpinocchio_default"
    with open("/proc/self/maps") as maps:
        paths = {line.split()[-1] for line in maps if "libpinocchio_default" in line}
    if len(paths) != 1:
        return None, {}, f"libpinocchio_default is mapped {len(paths)} times, not once"
    path = paths.pop()
    try:
        lib = ctypes.CDLL(path)  # already loaded by the bindings: dlopen returns it
        addresses = {
            name: ctypes.cast(getattr(lib, symbol), ctypes.c_void_p).value or 0
            for name, symbol in SYMBOLS.items()
        }
    except (OSError, AttributeError) as err:
        return None, {}, f"{path} does not export Pinocchio 4.1's instantiations: {err}"
    if not all(addresses.values()):
        return None, {}, f"{path} has a null address for one of the instantiations"
    return lib, addresses, ""


def _external(name: str, signature: types.Type) -> types.ExternalFunction:
    """The instantiation ``name`` of :data:`SYMBOLS`, linked as ``ortho_gym_pin_<name>``
    (to an address of 0, never called, when the library is unusable: :func:`handles`
    then returns ``None`` and no kernel runs)."""
    symbol = f"ortho_gym_pin_{name}"
    binding.add_symbol(symbol, _library()[1].get(name, 0))
    return types.ExternalFunction(symbol, signature)


_ptr, _i32, _u64 = types.intp, types.int32, types.uint64
_crba = _external("crba", _ptr(_ptr, _ptr, _ptr, _i32))
_coriolis = _external("coriolis", _ptr(_ptr, _ptr, _ptr, _ptr))
_gravity = _external("gravity", _ptr(_ptr, _ptr, _ptr))
_jacobians_time_variation = _external("jacobians_time_variation", _ptr(_ptr, _ptr, _ptr, _ptr))
_frame_placement = _external("frame_placement", _ptr(_ptr, _ptr, _u64))
_frame_jacobian = _external("frame_jacobian", types.void(_ptr, _ptr, _u64, _i32, _ptr))
_frame_jacobian_dot = _external(
    "frame_jacobian_time_variation", types.void(_ptr, _ptr, _u64, _i32, _ptr)
)
_torque_regressor = _external("torque_regressor", _ptr(_ptr, _ptr, _ptr, _ptr, _ptr))
_MEMCPY = "ortho_gym_memcpy"  # (registered by bullet_capi too: the same address)
binding.add_symbol(
    _MEMCPY, ctypes.cast(ctypes.CDLL(ctypes.util.find_library("c")).memcpy, ctypes.c_void_p).value
)
_memcpy = types.ExternalFunction(_MEMCPY, _ptr(types.voidptr, _ptr, _ptr))


def _holder_type(holder: int) -> bytes:
    """The mangled name of a boost.python holder's dynamic type (Itanium C++ ABI: the
    vtable's entry −1 is the ``std::type_info``, whose second word is the name)."""
    vtable = ctypes.c_void_p.from_address(holder).value or 0
    info = ctypes.c_void_p.from_address(vtable - 8).value if vtable else 0
    name = ctypes.c_void_p.from_address(info + 8).value if info else 0
    return ctypes.string_at(name) if name else b""


def _held_address(obj: object, cls: bytes) -> int:
    """The address of the C++ object of class ``cls`` (mangled, e.g. ``9pinocchio7DataTpl``)
    a boost.python instance holds: after its holder's two header words in a
    ``value_holder`` (an object returned by value: ``createData()``), where the pointer
    found there points in a ``pointer_holder`` of a ``unique_ptr`` (an object made by a
    Python constructor: ``pin.Model(model)``); 0 for any other holder. The Model's sizes
    then check the offset, which Model and Data share (both have Eigen's alignment)."""
    holder = ctypes.c_void_p.from_address(id(obj) + _HOLDER_FIELD).value or 0
    if not holder:
        return 0
    kind = _holder_type(holder)
    if kind.startswith(b"N5boost6python7objects12value_holderIN" + cls + b"IdLi0E"):
        return holder + _HELD_OFFSET
    if kind.startswith(b"N5boost6python7objects14pointer_holderISt10unique_ptrIN" + cls):
        return ctypes.c_void_p.from_address(holder + _HELD_OFFSET).value or 0
    return 0


def _model_address(model: pin.Model) -> tuple[int, list[int]]:
    """The address of ``model``'s C++ ``ModelTpl`` (0 if not found: its sizes nq, nv,
    njoints, nbodies, nframes are checked), and the sizes read."""
    at = _held_address(model, b"9pinocchio8ModelTpl")
    if not at:
        return 0, []
    sizes = list((ctypes.c_int32 * 6).from_address(at))
    expected = [model.njoints, model.nbodies, model.nframes]
    # (Pinocchio 4 has nvExtended after nv; 3 has not)
    if sizes[:2] == [model.nq, model.nv] and expected in (sizes[2:5], sizes[3:6]):
        return at, sizes
    return 0, sizes


def _data_address(model_at: int, model: pin.Model, data: pin.Data, crba: ctypes._CFuncPtr) -> int:
    """The address of ``data``'s C++ ``DataTpl`` (0 if not found): ``crba`` through it must
    write the very ``M`` the bindings expose (same buffer, same values as ``pin.crba``)."""
    at = _held_address(data, b"9pinocchio7DataTpl")
    if not at:
        return 0
    q = pin.neutral(model)
    expected = pin.crba(model, data, q).copy()
    header = (ctypes.c_int64 * 8)(q.ctypes.data, q.shape[0])
    mass = data.M  # the bindings' view of data.M (shares its buffer)
    written = crba(model_at, at, ctypes.addressof(header), CONVENTION_LOCAL)
    if not written:
        return 0
    pointer, rows, cols = (ctypes.c_int64 * 3).from_address(written)
    if (pointer, rows, cols) != (mass.ctypes.data, model.nv, model.nv):
        return 0
    return at if np.array_equal(np.triu(mass) + np.triu(mass, 1).T, expected) else 0


def handles(model: pin.Model, data: pin.Data, frame: int) -> tuple[Handles | None, str]:
    """The :class:`Handles` of ``model`` and ``data`` for the kernels here, or ``None`` and
    why not. Checked: the ``Model`` found has the model's nq, nv, njoints, nbodies and
    nframes, and ``crba`` through the two writes the very ``M`` (same buffer, same values)
    the bindings' ``crba`` gives (the check leaves ``data`` as ``pin.crba`` at the neutral q
    leaves it)."""
    if not isinstance(model, pin.Model) or not isinstance(data, pin.Data):
        return None, f"{type(model).__name__}, {type(data).__name__} are not pin.Model, pin.Data"
    if os.environ.get("ORTHO_GYM_PINOCCHIO_CAPI", "1") == "0":
        return None, "ORTHO_GYM_PINOCCHIO_CAPI=0: the Pinocchio bindings are called"
    lib, addresses, reason = _library()
    if lib is None:
        return None, reason
    if not 0 <= frame < model.nframes:
        return None, f"frame {frame} is not one of the model's {model.nframes}"
    model_at, sizes = _model_address(model)
    if not model_at:
        return None, f"no C++ model with the model's sizes found (last read: {sizes})"
    crba = ctypes.CFUNCTYPE(ctypes.c_void_p, *[ctypes.c_void_p] * 3, ctypes.c_int32)(
        addresses["crba"]
    )
    data_at = _data_address(model_at, model, data, crba)
    if not data_at:
        return None, "crba through the C++ data found does not write the data's M"
    return Handles(model_at, data_at, int(frame)), ""


# ---------------------------------------------------------------------------- kernels
#
# Every buffer whose address a C++ function receives is an argument of the kernel (owned by
# the caller), never an array made inside it: numba may free a local array after its last
# use in Python terms, which is before the call that reads it through the address.

#: Length of the int64 ``words`` buffer of the kernels: Eigen headers of q (0–1), q̇ or v
#: (2–3), a (4–5), a (6, n) Jacobian (6–7), and a matrix header read back (8–10).
WORDS = 12


def workspace(n: int) -> tuple[Array, Array]:
    """(``words``, ``scratch``): the buffers of the kernels for n joints."""
    return np.zeros(WORDS, dtype=np.int64), np.zeros(10 * n * n)


@njit(**_JIT)
def _header(words: Array, at: int, x: Array) -> int:
    """``words[at:at + 2]`` made the Eigen header (data, size) of the contiguous float64
    vector ``x`` (a ``VectorXd`` or ``Ref<const VectorXd>`` as the callee reads it); its
    address."""
    words[at] = x.ctypes.data
    words[at + 1] = x.shape[0]
    return words.ctypes.data + 8 * at


@njit(**_JIT)
def _read_matrix(address: int, scratch: Array, words: Array, out: Array) -> None:
    """``out`` (r, c), C order, from the column-major ``MatrixXd`` at ``address`` (whose
    r × c must be out's)."""
    _memcpy(words[8:].ctypes, address, 24)
    rows, cols = out.shape[0], out.shape[1]
    _memcpy(scratch.ctypes, words[8], rows * cols * 8)
    for j in range(cols):
        for i in range(rows):
            out[i, j] = scratch[j * rows + i]


@njit(**_JIT)
def _frame_jacobian_rows(
    model: int, data: int, frame: int, rate: bool, scratch: Array, words: Array, out: Array
) -> None:  # fmt: skip
    """The linear rows (3, n) of ``getFrameJacobian`` (``rate``: of
    ``getFrameJacobianTimeVariation``) in LOCAL_WORLD_ALIGNED axes, into a zeroed (6, n)
    matrix as the bindings' getters do."""
    n = out.shape[1]
    for i in range(6 * n):
        scratch[i] = 0.0
    words[6] = scratch.ctypes.data
    words[7] = n
    header = words.ctypes.data + 8 * 6
    if rate:
        _frame_jacobian_dot(model, data, frame, LOCAL_WORLD_ALIGNED, header)
    else:
        _frame_jacobian(model, data, frame, LOCAL_WORLD_ALIGNED, header)
    for j in range(n):
        for i in range(3):
            out[i, j] = scratch[6 * j + i]


@njit(**_JIT)
def _tip_terms(
    model: int, data: int, frame: int, scratch: Array, words: Array, position: Array,
    jacobian: Array, jacobian_dot: Array,
) -> None:  # fmt: skip
    """x (3,), J_x and J̇_x (3, n) of the frame from the placements, Jacobians and their
    time variation in ``data`` (``updateFramePlacement``, then the two getters)."""
    placement = _frame_placement(model, data, frame)
    _memcpy(position.ctypes, placement + 72, 24)  # SE3: R (9 doubles), then p
    _frame_jacobian_rows(model, data, frame, False, scratch, words, jacobian)
    _frame_jacobian_rows(model, data, frame, True, scratch, words, jacobian_dot)


@njit(**_JIT)
def _mass_matrix(
    model: int, data: int, q_header: int, scratch: Array, words: Array, mass: Array
) -> None:
    """H(q) (n, n): ``crba`` (its upper triangle) mirrored as the bindings' ``crba`` does."""
    _read_matrix(_crba(model, data, q_header, CONVENTION_LOCAL), scratch, words, mass)
    n = mass.shape[0]
    for i in range(n):
        for j in range(i):
            mass[i, j] = mass[j, i]


@njit(**_JIT)
def tick_terms(
    model: int, data: int, frame: int, q: Array, dq: Array, words: Array, scratch: Array,
    position: Array, jacobian: Array, jacobian_dot: Array, mass: Array, coriolis: Array,
    gravity: Array,
) -> None:  # fmt: skip
    """x (m), J_x (m/rad), J̇_x (m/(rad·s)), H (kg·m²), C (kg·m²/s) and g (N·m) at (q, q̇)
    into the arrays: :meth:`RobotModel.tick_terms`' values bit for bit (the same calls:
    ``computeCoriolisMatrix``, the tip terms, ``crba``, ``computeGeneralizedGravity``). q, q̇
    contiguous float64 (n,); ``words``, ``scratch`` from :func:`workspace`."""
    q_header, dq_header = _header(words, 0, q), _header(words, 2, dq)
    _read_matrix(_coriolis(model, data, q_header, dq_header), scratch, words, coriolis)
    _tip_terms(model, data, frame, scratch, words, position, jacobian, jacobian_dot)
    _mass_matrix(model, data, q_header, scratch, words, mass)
    _memcpy(words[8:].ctypes, _gravity(model, data, q_header), 16)
    _memcpy(gravity.ctypes, words[8], gravity.shape[0] * 8)


@njit(**_JIT)
def inertia_terms(
    model: int, data: int, frame: int, q: Array, dq: Array, words: Array, scratch: Array,
    position: Array, jacobian: Array, jacobian_dot: Array, mass: Array,
) -> None:  # fmt: skip
    """x, J_x, J̇_x and H at (q, q̇) into the arrays: :meth:`RobotModel._tick_inertia_terms`'
    values bit for bit (``computeJointJacobiansTimeVariation``, the tip terms, ``crba``)."""
    q_header, dq_header = _header(words, 0, q), _header(words, 2, dq)
    _jacobians_time_variation(model, data, q_header, dq_header)
    _tip_terms(model, data, frame, scratch, words, position, jacobian, jacobian_dot)
    _mass_matrix(model, data, q_header, scratch, words, mass)


@njit(**_JIT)
def torque_regressor(
    model: int, data: int, q: Array, v: Array, a: Array, words: Array, scratch: Array,
    out: Array,
) -> None:  # fmt: skip
    """``computeJointTorqueRegressor(model, data, q, v, a)`` (n, 10 n) into ``out``: the RNEA
    regressor Y with Y Θ = H a + C(q, v) v + g (g that of ``model``; rad, rad/s, rad/s²)."""
    address = _torque_regressor(
        model, data, _header(words, 0, q), _header(words, 2, v), _header(words, 4, a)
    )
    _read_matrix(address, scratch, words, out)
