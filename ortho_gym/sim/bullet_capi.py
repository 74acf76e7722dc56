"""PyBullet's C API from compiled code: one tick's commands without Python objects.

Every ``pybullet`` call parses its Python arguments, looks the client up, sends one command to
the in-process physics server through Bullet's C API (``PhysicsClientC_API.h``) and builds its
result as Python tuples: ``getJointStates`` makes ~60 objects per call, ``getContactPoints``
~20 per point. The kernels here send the same commands through the same C functions, which
the ``pybullet`` extension exports, and write the results into numpy arrays. The server
receives the same commands with the same values, so the simulation is bit-identical to the
``pybullet`` calls (tested tick by tick).

Finding the client
------------------
``pybullet`` keeps its clients' handles in a static array, ``sPhysicsClients1[1024]``, that it
does not export. Its address is the module's load address plus the offset that the
extension's ELF symbol table (``.symtab``, present in the PyPI wheels) gives for it; the load
address is that of ``PyInit_pybullet`` minus its own offset. :func:`client_handle` reads the
handle of a connected client there and checks it: the C API must report as many bodies as
``pybullet`` does, and a second lookup for an unused id must find no handle. When anything
does not match (another build, a stripped extension, another platform), it returns ``None``
with the reason and the world keeps using the ``pybullet`` calls.

The kernels
-----------
The C functions are linked by name (``ortho_gym_b3…`` symbols registered with llvmlite), so
the machine code that numba caches on disk finds them again in every process, as the ILC's
LAPACK call does (:mod:`ortho_gym.baselines.ilc_kernels`). Handles are passed as integers,
which is what the C calling convention passes for a pointer. The status codes are those of
``SharedMemoryPublic.h`` of the Bullet release the wheels are built from (3.2.6–3.2.7); a
command whose status differs is reported (``False``/``-1``), never read.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import math
import os

import numpy as np
import pybullet
from llvmlite import binding
from numba import njit, types

from ortho_gym.type_aliases import Array

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}

#: ``EnumSharedMemoryServerStatus`` values (SharedMemoryPublic.h, Bullet 3.2.6/3.2.7).
CMD_ACTUAL_STATE_UPDATE_COMPLETED = 21
CMD_STEP_FORWARD_SIMULATION_COMPLETED = 26
CMD_CONTACT_POINT_INFORMATION_COMPLETED = 39
#: ``CONTROL_MODE_TORQUE`` (also ``pybullet.TORQUE_CONTROL``).
CONTROL_MODE_TORQUE = 1
#: Size of ``struct b3ContactPointData`` (bytes): 5 ints, 4 bytes of padding, 19 doubles. As
#: float64 columns: 0–2 the ints (see :data:`CONTACT_INT_FIELDS`), 3–5 the position on A,
#: 6–8 on B, 9–11 the normal on B, 12 the distance, 13 the normal force, 14 and 15 the two
#: lateral friction forces, 16–18 and 19–21 their directions.
CONTACT_POINT_BYTES = 176
CONTACT_COLUMNS = CONTACT_POINT_BYTES // 8
#: The ints of a contact point, as int32 columns of the same buffer: flags, body A, body B,
#: link A, link B.
CONTACT_INT_FIELDS = 5
#: Size of ``struct b3JointSensorState`` in float64: q, q̇, the 6 reaction wrench
#: components, the applied motor torque.
JOINT_STATE_DOUBLES = 9
#: Size of ``struct b3LinkState`` in float64: the centre of mass's position and orientation,
#: the local inertial frame's, the link frame's (position at :data:`LINK_FRAME_POSITION`), the
#: linear and angular velocities, the bounding box.
LINK_STATE_DOUBLES = 33
LINK_FRAME_POSITION = 14

_MAX_CLIENTS = 1024  # pybullet.c's MAX_PHYSICS_CLIENTS


def _symbol_offsets(path: str, names: tuple[str, ...]) -> dict[str, int]:
    """The ``.symtab`` values (offsets from the load address) of ``names`` in the ELF file
    ``path``; a name that is missing or defined twice is left out."""
    from elftools.elf.elffile import ELFFile

    with open(path, "rb") as f:
        elf = ELFFile(f)
        symtab = elf.get_section_by_name(".symtab")
        if symtab is None:
            return {}
        strtab = elf.get_section(symtab["sh_link"])
        f.seek(symtab["sh_offset"])
        raw = f.read(symtab["sh_size"])
        f.seek(strtab["sh_offset"])
        strings = f.read(strtab["sh_size"])
    # Elf64_Sym, read at once: a symbol-by-symbol walk takes ~1 s for this file, this ~10 ms
    symbols = np.frombuffer(raw, dtype=np.dtype([
        ("name", "<u4"), ("info", "u1"), ("other", "u1"), ("shndx", "<u2"),
        ("value", "<u8"), ("size", "<u8"),
    ]))  # fmt: skip
    found: dict[str, int] = {}
    for name in names:
        key = b"\0" + name.encode() + b"\0"
        starts, i = [], strings.find(key)
        while i >= 0:
            starts.append(i + 1)
            i = strings.find(key, i + 1)
        hits = symbols[np.isin(symbols["name"], starts) & (symbols["shndx"] != 0)]
        if len(hits) == 1:
            found[name] = int(hits["value"][0])
    return found


@functools.cache
def _library() -> tuple[ctypes.CDLL | None, int, str]:
    """(the loaded ``pybullet`` extension, the address of its client table, why not)."""
    path = pybullet.__file__
    if not path or os.name != "posix":
        return None, 0, f"the pybullet extension {path!r} is not an ELF shared object"
    try:
        offsets = _symbol_offsets(path, ("sPhysicsClients1", "PyInit_pybullet"))
        lib = ctypes.CDLL(path)  # the module already loaded: dlopen returns it
        entry = ctypes.cast(lib.PyInit_pybullet, ctypes.c_void_p).value
    except (OSError, AttributeError, ValueError) as err:
        return None, 0, f"cannot read the pybullet extension {path}: {err}"
    if "sPhysicsClients1" not in offsets or "PyInit_pybullet" not in offsets or not entry:
        return None, 0, f"{path} has no symbol table with pybullet's client array"
    return lib, entry - offsets["PyInit_pybullet"] + offsets["sPhysicsClients1"], ""


def client_handle(client_id: int, num_bodies: int) -> tuple[int | None, str]:
    """The C API handle of the connected ``pybullet`` client ``client_id``, or ``None`` and
    why not. ``num_bodies`` is what ``pybullet.getNumBodies`` reports for it (checked)."""
    lib, table, reason = _library()
    if lib is None:
        return None, reason
    if not 0 <= client_id < _MAX_CLIENTS - 1:
        return None, f"client id {client_id} outside pybullet's table"
    handle = ctypes.c_void_p.from_address(table + 8 * client_id).value
    if not handle:
        return None, f"no handle at pybullet's table entry for client {client_id}"
    lib.b3CanSubmitCommand.argtypes = [ctypes.c_void_p]
    lib.b3GetNumBodies.argtypes = [ctypes.c_void_p]
    if not lib.b3CanSubmitCommand(handle) or lib.b3GetNumBodies(handle) != num_bodies:
        return None, "the handle found does not answer as pybullet's client does"
    return handle, ""


@functools.cache
def client_table() -> memoryview | None:
    """``pybullet``'s table of client handles, ``sPhysicsClients1``, as 1024 unsigned 64-bit
    ints (the handle of client id i at [i], 0 for a free id), read in place; None when the
    table cannot be found (see :func:`client_handle`).

    ``pybullet.disconnect`` frees the client and zeroes its entry, and a later ``connect``
    may fill the entry with another handle: a client whose entry no longer holds the handle
    it was connected with is gone, and its handle must not reach the C API. Reading the
    entry costs ~0.15 µs (``pybullet.isConnected`` ~0.5 µs, and it cannot tell a reused id).
    """
    lib, table, _ = _library()
    if lib is None:
        return None
    entries = (ctypes.c_uint64 * _MAX_CLIENTS).from_address(table)
    return memoryview(entries).cast("B").cast("Q")


def _address(name: str) -> int:
    lib = _library()[0]
    if lib is None:
        return 0
    return ctypes.cast(getattr(lib, name), ctypes.c_void_p).value or 0


def _external(name: str, signature: types.Type) -> types.ExternalFunction:
    """The exported C function ``name`` of the pybullet extension, linked as
    ``ortho_gym_<name>`` (to an address of 0, never called, when the extension is unusable:
    :func:`client_handle` then returns ``None`` and no kernel runs)."""
    symbol = f"ortho_gym_{name}"
    binding.add_symbol(symbol, _address(name))
    return types.ExternalFunction(symbol, signature)


_i32, _ptr, _f64 = types.int32, types.intp, types.float64
_submit = _external("b3SubmitClientCommandAndWaitStatus", _ptr(_ptr, _ptr))
_status_type = _external("b3GetStatusType", _i32(_ptr))
_init_step = _external("b3InitStepSimulationCommand", _ptr(_ptr))
_init_control = _external("b3JointControlCommandInit2", _ptr(_ptr, _i32, _i32))
_set_torque = _external("b3JointControlSetDesiredForceTorque", _i32(_ptr, _i32, _f64))
_init_state = _external("b3RequestActualStateCommandInit", _ptr(_ptr, _i32))
_joint_state = _external("b3GetJointState", _i32(_ptr, _ptr, _i32, types.voidptr))
_link_velocity = _external("b3RequestActualStateCommandComputeLinkVelocity", _i32(_ptr, _i32))
_forward_kinematics = _external(
    "b3RequestActualStateCommandComputeForwardKinematics", _i32(_ptr, _i32)
)
_link_state = _external("b3GetLinkState", _i32(_ptr, _ptr, _i32, types.voidptr))
_init_pose = _external("b3CreatePoseCommandInit", _ptr(_ptr, _i32))
_pose_position = _external("b3CreatePoseCommandSetBasePosition", _i32(_ptr, _f64, _f64, _f64))
_pose_orientation = _external(
    "b3CreatePoseCommandSetBaseOrientation", _i32(_ptr, _f64, _f64, _f64, _f64)
)
_init_contacts = _external("b3InitRequestContactPointInformation", _ptr(_ptr))
_filter_body_a = _external("b3SetContactFilterBodyA", types.void(_ptr, _i32))
_filter_body_b = _external("b3SetContactFilterBodyB", types.void(_ptr, _i32))
_filter_link_a = _external("b3SetContactFilterLinkA", types.void(_ptr, _i32))
_filter_link_b = _external("b3SetContactFilterLinkB", types.void(_ptr, _i32))
_contact_info = _external("b3GetContactPointInformation", types.void(_ptr, types.voidptr))
_MEMCPY = "ortho_gym_memcpy"
binding.add_symbol(
    _MEMCPY, ctypes.cast(ctypes.CDLL(ctypes.util.find_library("c")).memcpy, ctypes.c_void_p).value
)
_memcpy = types.ExternalFunction(_MEMCPY, _ptr(types.voidptr, _ptr, _ptr))


@njit(**_JIT)
def send_torques(handle: int, body: int, dofs: Array, tau: Array) -> bool:
    """``setJointMotorControlArray(body, …, TORQUE_CONTROL, forces=tau)``: one torque command
    (N·m) per degree of freedom ``dofs[i]`` (PyBullet's u-index of the joint, int32), for
    the coming tick. False if the server did not accept it."""
    command = _init_control(handle, body, CONTROL_MODE_TORQUE)
    for i in range(dofs.shape[0]):
        _set_torque(command, dofs[i], tau[i])
    return _submit(handle, command) != 0


@njit(**_JIT)
def step_simulation(handle: int) -> bool:
    """``stepSimulation()``: one physics tick. False if the server did not complete it."""
    status = _submit(handle, _init_step(handle))
    return _status_type(status) == CMD_STEP_FORWARD_SIMULATION_COMPLETED


@njit(**_JIT)
def send_torques_and_step(handle: int, body: int, dofs: Array, tau: Array) -> bool:
    """:func:`send_torques` then :func:`step_simulation`, in one call."""
    if not send_torques(handle, body, dofs, tau):
        return False
    return step_simulation(handle)


@njit(**_JIT)
def read_joint_states(
    handle: int, body: int, joints: Array, scratch: Array, q: Array, dq: Array
) -> int:
    """``getJointStates(body, joints)``'s positions (rad) and velocities (rad/s) into ``q``
    and ``dq``; ``scratch`` holds one ``b3JointSensorState`` (9 float64). 1 if every value
    is finite, 0 if one is not (NaN, ±inf), −1, with ``q`` and ``dq`` unspecified, if the
    server did not answer."""
    status = _submit(handle, _init_state(handle, body))
    if _status_type(status) != CMD_ACTUAL_STATE_UPDATE_COMPLETED:
        return -1
    finite = 1
    for i in range(joints.shape[0]):
        if _joint_state(handle, status, joints[i], scratch.ctypes) == 0:
            return -1
        q[i] = scratch[0]
        dq[i] = scratch[1]
        if not (math.isfinite(q[i]) and math.isfinite(dq[i])):
            finite = 0
    return finite


@njit(**_JIT)
def read_contact_points(
    handle: int, body_a: int, body_b: int, link_a: int, link_b: int, info: Array, out: Array
) -> int:
    """``getContactPoints(body_a, body_b, link_a, link_b)``: the number of points, their
    ``b3ContactPointData`` copied into the rows of ``out`` (float64, shape (k, 22); see
    :data:`CONTACT_POINT_BYTES` for the columns) as far as k rows reach; −1 if the server did
    not answer. ``info`` (int64, 2) receives ``b3ContactInformation`` (count, pointer)."""
    command = _init_contacts(handle)
    _filter_body_a(command, body_a)
    _filter_body_b(command, body_b)
    _filter_link_a(command, link_a)
    _filter_link_b(command, link_b)
    if _status_type(_submit(handle, command)) != CMD_CONTACT_POINT_INFORMATION_COMPLETED:
        return -1
    _contact_info(handle, info.ctypes)
    count = int(info[0] & 0xFFFFFFFF)
    kept = min(count, out.shape[0])
    if kept > 0:
        _memcpy(out.ctypes, info[1], kept * CONTACT_POINT_BYTES)
    return count


@njit(**_JIT)
def read_link_frame_position(
    handle: int, body: int, link: int, scratch: Array, position: Array
) -> bool:
    """``getLinkState(body, link, computeLinkVelocity=1, computeForwardKinematics=1)[4]``, the
    world position (m) of the link's frame, into ``position``; ``scratch`` holds one
    ``b3LinkState`` (:data:`LINK_STATE_DOUBLES` float64). The same command as pybullet's
    (the forward kinematics is computed on the server as it is for the Python call). False if
    the server did not answer."""
    command = _init_state(handle, body)
    _link_velocity(command, 1)
    _forward_kinematics(command, 1)
    status = _submit(handle, command)
    if _status_type(status) != CMD_ACTUAL_STATE_UPDATE_COMPLETED:
        return False
    if _link_state(handle, status, link, scratch.ctypes) == 0:
        return False
    for i in range(3):
        position[i] = scratch[LINK_FRAME_POSITION + i]
    return True


@njit(**_JIT)
def reset_base_pose(handle: int, body: int, position: Array, quaternion: Array) -> bool:
    """``resetBasePositionAndOrientation(body, position, quaternion)`` (m; x, y, z, w): the
    commands pybullet sends. False if the server did not answer."""
    command = _init_pose(handle, body)
    _pose_position(command, position[0], position[1], position[2])
    _pose_orientation(command, quaternion[0], quaternion[1], quaternion[2], quaternion[3])
    return _submit(handle, command) != 0
