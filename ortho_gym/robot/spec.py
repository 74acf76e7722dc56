"""Robot specs: a fixed-base URDF of revolute joints plus a spherical tool tip.

A :class:`RobotSpec` names a source URDF, the link that carries the tool, the tool offset in
that link's frame, the tool-tip radius and mass, the joint damping B₀ and a home posture.
:meth:`RobotSpec.build_urdf` writes (once, cached by content) the URDF that *both* the
simulator and the Pinocchio model load: the source URDF with

* a fixed joint ``ortho_tool_joint`` and a link ``ortho_tool_tip`` (a sphere of ``tool_radius``,
  visual + collision, with ``tool_mass`` and the inertia of a solid sphere), attached to
  ``tool_link`` at ``tool_offset``;
* every joint listed in ``locked_joints`` turned into a fixed joint at the given angle (the
  Panda's fingers), its child links kept as rigid bodies;
* ``<dynamics damping>`` of each movable joint set to ``joint_damping`` (B₀, N·m·s/rad);
* mesh file names made absolute so the file loads from any directory.

The robot base is always at the world origin with identity orientation; tasks place the
surfaces in the robot's workspace.

Further conventions of the generated file
-----------------------------------------
* The frame of ``ortho_tool_tip`` is at the sphere centre with the orientation of
  ``tool_link``; its inertial frame coincides with it, so PyBullet's link (centre-of-mass)
  frame of the tip is the sphere centre as well.
* The tool link also carries a visual-only shaft (a thin cylinder from the ``tool_link``
  origin to the sphere centre); it has neither mass nor collision.
* ``continuous`` joints become ``revolute`` joints with limits ±:data:`UNLIMITED_ANGLE` so that
  Pinocchio models them with one coordinate (nq = nv); revolute joints without ``<limit>``
  get the same range.
* Joint ``friction`` is set to 0: the model knows only viscous damping B₀.
* A locked joint at value θ becomes a fixed joint whose origin is the old origin composed
  with the joint motion at θ (a rotation about the axis for revolute joints, a translation
  along it for prismatic ones).
* The movable joints must form one serial chain from the root link to ``tool_link``
  (branches of fixed joints, like locked fingers, are allowed); ``joint_names`` lists them
  from the base outwards, the order both Pinocchio and PyBullet use.
"""

from __future__ import annotations

import functools
import hashlib
import math
import os
import re
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

#: Name of the tool-tip link (and Pinocchio frame) that every generated URDF carries.
TOOL_LINK = "ortho_tool_tip"
#: Name of the fixed joint that attaches the tool tip.
TOOL_JOINT = "ortho_tool_joint"
#: Position limit (rad) written for continuous joints and revolute joints without limits.
UNLIMITED_ANGLE = 1000.0
#: Joint types a generated URDF may keep movable.
MOVABLE_JOINT_TYPES: tuple[str, ...] = ("revolute", "continuous")
#: Joint types a source URDF may contain (before locking).
_LOCKABLE_TYPES: tuple[str, ...] = ("revolute", "continuous", "prismatic")
_VALID_SOURCE_TYPES: tuple[str, ...] = ("revolute", "continuous", "fixed")

_Float3 = tuple[float, float, float]
_Matrix = tuple[_Float3, _Float3, _Float3]


@dataclass(frozen=True)
class RobotSpec:
    """A robot arm with a spherical tool tip.

    Parameters
    ----------
    name: short identifier (``"iiwa7"``).
    urdf: path of the source URDF (absolute, or relative to ``pybullet_data``), or the URDF
        text itself when it starts with ``"<"`` (used by ``planar2``).
    tool_link: name of the link that carries the tool.
    tool_offset: position (m) of the tool-tip centre in ``tool_link``'s frame.
    tool_radius: radius r (m) of the spherical tip.
    tool_mass: mass (kg) of the tip.
    joint_damping: B₀ (N·m·s/rad), one value for all joints or one per movable joint.
    home: home posture (rad), one per movable joint; ``None`` means all zeros.
    locked_joints: ``(joint_name, angle)`` pairs turned into fixed joints.

    Raises
    ------
    ValueError
        On a non-finite or out-of-range scalar field (checked at construction); a bad URDF,
        tool link or vector length is reported by :meth:`build_urdf` / :meth:`joint_names`.
    """

    name: str
    urdf: str
    tool_link: str
    tool_offset: tuple[float, float, float]
    tool_radius: float = 0.01
    tool_mass: float = 0.1
    joint_damping: float | tuple[float, ...] = 0.0
    home: tuple[float, ...] | None = None
    locked_joints: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"robot name {self.name!r} must be a non-empty string")
        if not isinstance(self.urdf, str) or not self.urdf:
            raise ValueError(f"urdf {self.urdf!r} must be a path or URDF text")
        offset = tuple(float(v) for v in self.tool_offset)
        if len(offset) != 3 or not all(math.isfinite(v) for v in offset):
            raise ValueError(f"tool_offset {self.tool_offset!r} must be 3 finite numbers (m)")
        object.__setattr__(self, "tool_offset", offset)
        radius = float(self.tool_radius)
        if not (math.isfinite(radius) and radius > 0.0):
            raise ValueError(f"tool_radius {self.tool_radius!r} must be finite and > 0 (m)")
        object.__setattr__(self, "tool_radius", radius)
        mass = float(self.tool_mass)
        if not (math.isfinite(mass) and mass >= 0.0):
            raise ValueError(f"tool_mass {self.tool_mass!r} must be finite and >= 0 (kg)")
        object.__setattr__(self, "tool_mass", mass)
        if isinstance(self.joint_damping, int | float):
            damping: float | tuple[float, ...] = float(self.joint_damping)
            values: tuple[float, ...] = (damping,)
        else:
            damping = values = tuple(float(v) for v in self.joint_damping)
        if not all(math.isfinite(v) and v >= 0.0 for v in values):
            raise ValueError(
                f"joint_damping {self.joint_damping!r} must be finite and >= 0 (N·m·s/rad)"
            )
        object.__setattr__(self, "joint_damping", damping)
        if self.home is not None:
            home = tuple(float(v) for v in self.home)
            if not all(math.isfinite(v) for v in home):
                raise ValueError(f"home {self.home!r} must be finite (rad)")
            object.__setattr__(self, "home", home)
        locked = tuple((str(j), float(v)) for j, v in self.locked_joints)
        if not all(math.isfinite(v) for _, v in locked):
            raise ValueError(f"locked_joints {self.locked_joints!r} must have finite values")
        object.__setattr__(self, "locked_joints", locked)

    def build_urdf(self) -> Path:
        """Write the generated URDF (cached by content hash) and return its path.

        The file is ``<cache>/ortho_gym/urdf/<name>-<sha256[:16]>.urdf`` with ``<cache>`` =
        ``$XDG_CACHE_HOME`` or ``~/.cache`` (the system temporary directory if that is not
        writable). It is written atomically (temporary file + ``os.replace``) and only when
        missing, so repeated calls, other processes and vector-env workers share it.

        Raises
        ------
        ValueError
            If the source URDF cannot be read or fails validation (see :func:`robot_from_urdf`).
        """
        text, _ = _generate(self, _source_stamp(self.urdf))
        digest = hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]
        safe = re.sub(r"[^A-Za-z0-9_.-]", "_", self.name)
        filename = f"{safe}-{digest}.urdf"
        for directory in _cache_dirs():
            path = directory / filename
            if path.is_file():
                return path
            try:
                directory.mkdir(parents=True, exist_ok=True)
                fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{safe}-", suffix=".tmp")
                try:
                    with os.fdopen(fd, "w", encoding="utf-8") as stream:
                        stream.write(text)
                    os.replace(tmp, path)
                except BaseException:
                    Path(tmp).unlink(missing_ok=True)
                    raise
                return path
            except OSError:
                continue
        raise OSError(f"cannot write the generated URDF {filename!r} to any cache directory")

    def joint_names(self) -> tuple[str, ...]:
        """Names of the movable (revolute) joints of the generated URDF, in chain order."""
        _, names = _generate(self, _source_stamp(self.urdf))
        return names

    def damping_vector(self) -> tuple[float, ...]:
        """B₀ as one value (N·m·s/rad) per movable joint; ``ValueError`` on a bad length."""
        return _damping_values(self, len(self.joint_names()))

    def home_vector(self) -> tuple[float, ...]:
        """The home posture (rad), one per movable joint; ``ValueError`` on a bad length."""
        n = len(self.joint_names())
        if self.home is None:
            return (0.0,) * n
        if len(self.home) != n:
            raise ValueError(
                f"home {self.home!r} has {len(self.home)} values; robot {self.name!r} has "
                f"{n} movable joints"
            )
        return self.home


# --------------------------------------------------------------------------------------
# URDF generation
# --------------------------------------------------------------------------------------


def _cache_dirs() -> tuple[Path, ...]:
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return (base / "ortho_gym" / "urdf", Path(tempfile.gettempdir()) / "ortho_gym" / "urdf")


def _resolve_source(urdf: str) -> Path:
    path = Path(urdf).expanduser()
    if not path.is_absolute():
        import pybullet_data  # data-only package: no pybullet import

        path = Path(pybullet_data.getDataPath()) / path
    return path


def _source_stamp(urdf: str) -> str:
    """SHA-256 of a source file's bytes (keys the in-process cache), ``""`` for URDF text.

    The content, not the modification time, so that an edit is never missed (an edit within
    the file system's time resolution, or a file copied over with its old time).
    """
    if urdf.lstrip().startswith("<"):
        return ""
    try:
        return hashlib.sha256(_resolve_source(urdf).read_bytes()).hexdigest()
    except OSError:
        return "unreadable"


@functools.lru_cache(maxsize=1024)
def _file_digest(path: str, mtime_ns: int, size: int) -> str:
    """SHA-256 of a file's bytes (memoised by its path, modification time and size)."""
    del mtime_ns, size
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _mesh_files(urdf_text: str) -> tuple[str, ...]:
    """The (absolute) mesh file names a generated URDF refers to, sorted, without repeats."""
    return tuple(sorted(set(re.findall(r'<mesh[^>]*filename="([^"]+)"', urdf_text))))


def missing_meshes(spec: RobotSpec) -> tuple[str, ...]:
    """The mesh files the spec's URDF names (resolved to absolute paths) that do not exist."""
    text, _ = _generate(spec, _source_stamp(spec.urdf))
    return tuple(mesh for mesh in _mesh_files(text) if not os.path.isfile(mesh))


def urdf_load_error(spec: RobotSpec, generated: Path, reason: str) -> str:
    """A message for a URDF the simulator refused, naming the user's file, not the generated one."""
    source = (
        f"the URDF text of robot {spec.name!r}"
        if spec.urdf.lstrip().startswith("<")
        else f"the URDF file {str(_resolve_source(spec.urdf))!r} of robot {spec.name!r}"
    )
    missing = missing_meshes(spec)
    if missing:
        why = "it names mesh files that do not exist: " + ", ".join(repr(m) for m in missing)
    else:
        why = f"PyBullet says: {reason}"
    return f"cannot load {source} (generated as {str(generated)!r}): {why}"


def content_digest(spec: RobotSpec) -> str:
    """A hash of everything that shapes the robot: its fields, URDF bytes and every mesh.

    Keys the disk cache of references (:mod:`ortho_gym.reference.task`): editing a user's
    URDF (a link length, an inertia) or a mesh it names gives another digest. A mesh that
    cannot be read is hashed as missing (the simulator reports it when loading).
    """
    stamp = _source_stamp(spec.urdf)
    text, _ = _generate(spec, stamp)
    digest = hashlib.sha256(repr(spec).encode())
    digest.update(stamp.encode())
    digest.update(text.encode())
    for mesh in _mesh_files(text):
        digest.update(mesh.encode())
        try:
            info = os.stat(mesh)
            digest.update(_file_digest(mesh, info.st_mtime_ns, info.st_size).encode())
        except OSError:
            digest.update(b"missing")
    return digest.hexdigest()


def _damping_values(spec: RobotSpec, n: int) -> tuple[float, ...]:
    if isinstance(spec.joint_damping, float):
        return (spec.joint_damping,) * n
    if len(spec.joint_damping) != n:
        raise ValueError(
            f"joint_damping {spec.joint_damping!r} has {len(spec.joint_damping)} values; "
            f"robot {spec.name!r} has {n} movable joints (give 1 or {n} values)"
        )
    return spec.joint_damping


def _fmt(x: float) -> str:
    return repr(float(x))


def _vec(text: str | None) -> _Float3:
    if not text:
        return (0.0, 0.0, 0.0)
    parts = [float(v) for v in text.split()]
    if len(parts) != 3:
        raise ValueError(f"URDF vector {text!r} must have 3 components")
    return (parts[0], parts[1], parts[2])


def _rpy_to_matrix(rpy: _Float3) -> _Matrix:
    """URDF convention R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )


def _matrix_to_rpy(m: _Matrix) -> _Float3:
    pitch = math.atan2(-m[2][0], math.hypot(m[0][0], m[1][0]))
    if math.hypot(m[0][0], m[1][0]) < 1e-12:  # gimbal lock: put the whole yaw in roll = 0
        return (0.0, pitch, math.atan2(-m[0][1], m[1][1]))
    return (math.atan2(m[2][1], m[2][2]), pitch, math.atan2(m[1][0], m[0][0]))


def _axis_angle(axis: _Float3, angle: float) -> _Matrix:
    n = math.sqrt(sum(a * a for a in axis))
    if n == 0.0:
        raise ValueError(f"joint axis {axis!r} must be non-zero")
    x, y, z = (a / n for a in axis)
    c, s = math.cos(angle), math.sin(angle)
    t = 1.0 - c
    return (
        (t * x * x + c, t * x * y - s * z, t * x * z + s * y),
        (t * x * y + s * z, t * y * y + c, t * y * z - s * x),
        (t * x * z - s * y, t * y * z + s * x, t * z * z + c),
    )


def _matmul(a: _Matrix, b: _Matrix) -> _Matrix:
    def entry(i: int, j: int) -> float:
        return a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j]

    return (
        (entry(0, 0), entry(0, 1), entry(0, 2)),
        (entry(1, 0), entry(1, 1), entry(1, 2)),
        (entry(2, 0), entry(2, 1), entry(2, 2)),
    )


def _matvec(a: _Matrix, v: _Float3) -> _Float3:
    return (
        sum(a[0][k] * v[k] for k in range(3)),
        sum(a[1][k] * v[k] for k in range(3)),
        sum(a[2][k] * v[k] for k in range(3)),
    )


def _set_origin(elem: ET.Element, xyz: _Float3, rpy: _Float3) -> None:
    origin = elem.find("origin")
    if origin is None:
        origin = ET.SubElement(elem, "origin")
    origin.set("xyz", " ".join(_fmt(v) for v in xyz))
    origin.set("rpy", " ".join(_fmt(v) for v in rpy))


def _lock_joint(joint: ET.Element, value: float) -> None:
    """Turn a movable joint into a fixed one at ``value`` (rad or m)."""
    jtype = joint.get("type", "")
    if jtype not in _LOCKABLE_TYPES:
        raise ValueError(
            f"locked joint {joint.get('name')!r} has type {jtype!r}; lockable types: "
            f"{', '.join(_LOCKABLE_TYPES)}"
        )
    origin = joint.find("origin")
    xyz = _vec(origin.get("xyz") if origin is not None else None)
    rpy = _vec(origin.get("rpy") if origin is not None else None)
    axis_elem = joint.find("axis")
    axis = _vec(axis_elem.get("xyz")) if axis_elem is not None else (1.0, 0.0, 0.0)
    rot = _rpy_to_matrix(rpy)
    if jtype == "prismatic":
        n = math.sqrt(sum(a * a for a in axis))
        shift = _matvec(rot, (value * axis[0] / n, value * axis[1] / n, value * axis[2] / n))
        xyz = (xyz[0] + shift[0], xyz[1] + shift[1], xyz[2] + shift[2])
    else:
        rpy = _matrix_to_rpy(_matmul(rot, _axis_angle(axis, value)))
    _set_origin(joint, xyz, rpy)
    joint.set("type", "fixed")
    for tag in ("axis", "limit", "dynamics", "mimic", "safety_controller", "calibration"):
        for child in joint.findall(tag):
            joint.remove(child)


def _absolute_mesh(filename: str, base: Path | None) -> str:
    """Absolute path of a mesh; ``package://`` is resolved against the URDF's directory."""
    if filename.startswith("file://"):
        filename = filename[len("file://") :]
    if base is None or os.path.isabs(filename):
        return filename
    rest = filename[len("package://") :] if filename.startswith("package://") else filename
    candidates = [base / rest]
    if filename.startswith("package://"):  # ROS style: first component is the package name
        parts = Path(rest).parts
        for parent in (base, *base.parents):
            if len(parts) > 1:
                candidates.append(parent / Path(*parts[1:]))
                candidates.append(parent / rest)
    for candidate in candidates:
        if candidate.is_file():
            return str(candidate.resolve())
    return str(candidates[0].resolve())


def _shaft_rpy(direction: _Float3) -> _Float3:
    """rpy that turns the +z axis (a URDF cylinder's axis) onto ``direction``."""
    dx, dy, dz = direction
    return (0.0, math.atan2(math.hypot(dx, dy), dz), math.atan2(dy, dx))


def _add_tool(root: ET.Element, spec: RobotSpec) -> None:
    r, m = spec.tool_radius, spec.tool_mass
    inertia = 0.4 * m * r * r
    link = ET.SubElement(root, "link", {"name": TOOL_LINK})
    inertial = ET.SubElement(link, "inertial")
    ET.SubElement(inertial, "origin", {"xyz": "0 0 0", "rpy": "0 0 0"})
    ET.SubElement(inertial, "mass", {"value": _fmt(m)})
    ET.SubElement(
        inertial,
        "inertia",
        {
            "ixx": _fmt(inertia),
            "ixy": "0",
            "ixz": "0",
            "iyy": _fmt(inertia),
            "iyz": "0",
            "izz": _fmt(inertia),
        },
    )
    visual = ET.SubElement(link, "visual")
    ET.SubElement(visual, "origin", {"xyz": "0 0 0", "rpy": "0 0 0"})
    ET.SubElement(ET.SubElement(visual, "geometry"), "sphere", {"radius": _fmt(r)})
    material = ET.SubElement(visual, "material", {"name": "ortho_tool_red"})
    ET.SubElement(material, "color", {"rgba": "0.85 0.15 0.1 1"})
    length = math.sqrt(sum(v * v for v in spec.tool_offset))
    if length > r:
        ox, oy, oz = spec.tool_offset
        back = (-ox, -oy, -oz)
        shaft = ET.SubElement(link, "visual")
        ET.SubElement(
            shaft,
            "origin",
            {
                "xyz": " ".join(_fmt(0.5 * v) for v in back),
                "rpy": " ".join(_fmt(v) for v in _shaft_rpy(back)),
            },
        )
        ET.SubElement(
            ET.SubElement(shaft, "geometry"),
            "cylinder",
            {"radius": _fmt(0.4 * r), "length": _fmt(length)},
        )
        steel = ET.SubElement(shaft, "material", {"name": "ortho_tool_steel"})
        ET.SubElement(steel, "color", {"rgba": "0.6 0.6 0.65 1"})
    collision = ET.SubElement(link, "collision")
    ET.SubElement(collision, "origin", {"xyz": "0 0 0", "rpy": "0 0 0"})
    ET.SubElement(ET.SubElement(collision, "geometry"), "sphere", {"radius": _fmt(r)})
    joint = ET.SubElement(root, "joint", {"name": TOOL_JOINT, "type": "fixed"})
    ET.SubElement(joint, "parent", {"link": spec.tool_link})
    ET.SubElement(joint, "child", {"link": TOOL_LINK})
    ET.SubElement(
        joint, "origin", {"xyz": " ".join(_fmt(v) for v in spec.tool_offset), "rpy": "0 0 0"}
    )


def _chain(
    root: ET.Element, tool_link: str, source: str
) -> tuple[tuple[ET.Element, ...], tuple[str, ...]]:
    """Validate the tree; return the joints from the root link to ``tool_link`` and all links."""
    links = tuple(str(e.get("name")) for e in root.findall("link"))
    joints = root.findall("joint")
    parent_of: dict[str, ET.Element] = {}
    for joint in joints:
        child = joint.find("child")
        parent = joint.find("parent")
        if child is None or parent is None:
            raise ValueError(f"joint {joint.get('name')!r} in {source} lacks parent or child")
        parent_of[str(child.get("link"))] = joint
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        raise ValueError(f"URDF {source} must have exactly one root link, found {roots!r}")
    if tool_link not in links:
        raise ValueError(
            f"tool_link {tool_link!r} is not a link of {source}; valid choices: {', '.join(links)}"
        )
    path: list[ET.Element] = []
    link = tool_link
    while link in parent_of:
        joint = parent_of[link]
        path.append(joint)
        parent = joint.find("parent")
        link = str(parent.get("link")) if parent is not None else ""
        if len(path) > len(joints):
            raise ValueError(f"URDF {source} has a kinematic loop through link {link!r}")
    path.reverse()
    return tuple(path), links


def _link_inertial(link: ET.Element, source: str) -> tuple[float, list[list[float]]]:
    """(mass kg, 3×3 rotational inertia kg·m²) of a link; zeros without ``<inertial>``."""
    name = link.get("name")
    inertial = link.find("inertial")
    if inertial is None:
        return 0.0, [[0.0] * 3 for _ in range(3)]
    mass_elem = inertial.find("mass")
    inertia_elem = inertial.find("inertia")
    try:
        mass = float(mass_elem.get("value", "0")) if mass_elem is not None else 0.0
        values = {
            key: float(inertia_elem.get(key, "0")) if inertia_elem is not None else 0.0
            for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        }
    except ValueError as err:
        raise ValueError(f"link {name!r} of {source} has a non-numeric inertial: {err}") from None
    if not (math.isfinite(mass) and mass >= 0.0):
        raise ValueError(f"link {name!r} of {source} has mass {mass!r}; it must be ≥ 0 (kg)")
    if not all(math.isfinite(v) for v in values.values()):
        raise ValueError(f"link {name!r} of {source} has a non-finite inertia {values}")
    matrix = [
        [values["ixx"], values["ixy"], values["ixz"]],
        [values["ixy"], values["iyy"], values["iyz"]],
        [values["ixz"], values["iyz"], values["izz"]],
    ]
    return mass, matrix


def _check_inertials(root: ET.Element, source: str) -> None:
    """Validate every link's ``<inertial>``, naming the link (``ValueError``).

    A link with mass > 0 needs a positive definite rotational inertia whose principal
    moments satisfy the triangle inequality I₁ + I₂ ≥ I₃ (every physical body does;
    PyBullet silently replaces a violating tensor). A massless link is allowed only where it
    moves with a massive one: the root (the fixed base) and links fixed to their parent; the
    body that a movable joint turns (its child link and the links fixed to it) must have mass.
    """
    import numpy as np  # local: the spec module is imported by light tools

    links = {str(e.get("name")): e for e in root.findall("link")}
    masses: dict[str, float] = {}
    for name, link in links.items():
        mass, matrix = _link_inertial(link, source)
        masses[name] = mass
        if mass == 0.0:
            continue
        moments = np.linalg.eigvalsh(np.array(matrix))
        scale = max(float(np.max(np.abs(moments))), 1e-300)
        if moments[0] <= 1e-12 * scale or moments[0] <= 0.0:
            raise ValueError(
                f"link {name!r} of {source} has an inertia that is not positive definite "
                f"(principal moments {moments.tolist()} kg·m²); every moment must be > 0"
            )
        if moments[0] + moments[1] < moments[2] * (1.0 - 1e-9):
            raise ValueError(
                f"link {name!r} of {source} has principal moments {moments.tolist()} kg·m² "
                "that violate the triangle inequality I₁ + I₂ ≥ I₃ (no rigid body has them; "
                "PyBullet would replace the tensor)"
            )
    fixed_children: dict[str, list[str]] = {}
    movable_children: list[tuple[str, str]] = []
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            continue  # reported by _chain
        if joint.get("type") == "fixed":
            fixed_children.setdefault(str(parent.get("link")), []).append(str(child.get("link")))
        else:
            movable_children.append((str(joint.get("name")), str(child.get("link"))))

    def body_mass(link: str, depth: int = 0) -> float:
        if depth > len(links):
            return 0.0
        children = fixed_children.get(link, [])
        return masses.get(link, 0.0) + sum(body_mass(c, depth + 1) for c in children)

    for joint_name, child in movable_children:
        if body_mass(child) <= 0.0:
            raise ValueError(
                f"link {child!r} of {source}, moved by joint {joint_name!r}, has no mass (nor "
                "do the links fixed to it); every moving body needs a mass > 0 (kg)"
            )


def _process(spec: RobotSpec) -> tuple[ET.Element, tuple[str, ...]]:
    source_is_text = spec.urdf.lstrip().startswith("<")
    base: Path | None = None
    if source_is_text:
        source = f"the URDF text of {spec.name!r}"
        try:
            root = ET.fromstring(spec.urdf)
        except ET.ParseError as err:
            raise ValueError(f"{source} is not valid XML: {err}") from err
    else:
        path = _resolve_source(spec.urdf)
        source = str(path)
        if not path.is_file():
            raise ValueError(f"URDF file {source!r} does not exist")
        try:
            root = ET.parse(path).getroot()
        except ET.ParseError as err:
            raise ValueError(f"URDF file {source!r} is not valid XML: {err}") from err
        base = path.parent.resolve()
    if root.tag != "robot":
        raise ValueError(f"{source} has root element <{root.tag}>, expected <robot>")
    joints = {str(j.get("name")): j for j in root.findall("joint")}
    links = {str(e.get("name")) for e in root.findall("link")}
    for reserved, kind in ((TOOL_LINK, links), (TOOL_JOINT, set(joints))):
        if reserved in kind:
            raise ValueError(f"{source} already has an element named {reserved!r} (reserved)")

    for name, value in spec.locked_joints:
        if name not in joints:
            raise ValueError(
                f"locked joint {name!r} is not a joint of {source}; valid choices: "
                f"{', '.join(joints)}"
            )
        _lock_joint(joints[name], value)

    for name, joint in joints.items():
        jtype = joint.get("type", "")
        if jtype in ("floating", "planar"):
            raise ValueError(
                f"joint {name!r} of {source} has type {jtype!r}: the base must be fixed; "
                f"valid joint types: {', '.join(_VALID_SOURCE_TYPES)}"
            )
        if jtype not in _VALID_SOURCE_TYPES:
            raise ValueError(
                f"joint {name!r} of {source} has type {jtype!r}; valid joint types: "
                f"{', '.join(_VALID_SOURCE_TYPES)} (lock other joints with locked_joints)"
            )
        if jtype != "fixed" and joint.find("mimic") is not None:
            raise ValueError(f"joint {name!r} of {source} is a mimic joint: lock it instead")

    _check_inertials(root, source)
    path, _ = _chain(root, spec.tool_link, source)
    chain = [j for j in path if j.get("type") in MOVABLE_JOINT_TYPES]
    on_chain = {id(j) for j in chain}
    stray = [n for n, j in joints.items() if j.get("type") != "fixed" and id(j) not in on_chain]
    if stray:
        raise ValueError(
            f"movable joints {stray!r} of {source} are not on the chain from the base to "
            f"tool_link {spec.tool_link!r}; lock them with locked_joints"
        )
    names = tuple(str(j.get("name")) for j in chain)
    if not names:
        raise ValueError(f"{source} has no movable joint between the base and {spec.tool_link!r}")
    damping = _damping_values(spec, len(names))

    for joint, b in zip(chain, damping, strict=True):
        limit = joint.find("limit")
        if joint.get("type") == "continuous" or limit is None:
            joint.set("type", "revolute")
            if limit is None:
                limit = ET.SubElement(joint, "limit", {"effort": "1000", "velocity": "1000"})
            limit.set("lower", _fmt(-UNLIMITED_ANGLE))
            limit.set("upper", _fmt(UNLIMITED_ANGLE))
        for dyn in joint.findall("dynamics"):
            joint.remove(dyn)
        ET.SubElement(joint, "dynamics", {"damping": _fmt(b), "friction": "0"})

    for mesh in root.iter("mesh"):
        filename = mesh.get("filename")
        if filename:
            mesh.set("filename", _absolute_mesh(filename, base))
    _add_tool(root, spec)
    return root, names


@functools.lru_cache(maxsize=64)
def _generate(spec: RobotSpec, stamp: str) -> tuple[str, tuple[str, ...]]:
    """The generated URDF text and the movable joint names (``stamp`` keys the cache)."""
    del stamp
    root, names = _process(spec)
    ET.indent(root, space="  ")
    body = ET.tostring(root, encoding="unicode")
    header = (
        '<?xml version="1.0" ?>\n'
        f"<!-- generated by ortho_gym.robot.spec for robot {spec.name!r}; do not edit -->\n"
    )
    return header + body + "\n", names


# --------------------------------------------------------------------------------------
# Named robots
# --------------------------------------------------------------------------------------


def _box_inertia(m: float, lx: float, ly: float, lz: float) -> str:
    return (
        f'<inertia ixx="{m * (ly**2 + lz**2) / 12:.12g}" ixy="0" ixz="0" '
        f'iyy="{m * (lx**2 + lz**2) / 12:.12g}" iyz="0" izz="{m * (lx**2 + ly**2) / 12:.12g}"/>'
    )


#: Shoulder height (m) of ``planar2`` on its pedestal.
PLANAR2_SHOULDER_HEIGHT = 0.5
#: Link lengths (m) of ``planar2``: shoulder→elbow, elbow→tool-tip centre.
PLANAR2_LINK_LENGTHS = (0.5, 0.42)

_PLANAR2_URDF = f"""<?xml version="1.0" ?>
<robot name="planar2">
  <material name="planar_grey"><color rgba="0.35 0.35 0.4 1"/></material>
  <material name="planar_blue"><color rgba="0.3 0.5 0.85 1"/></material>
  <material name="planar_orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="5.0"/>
      {_box_inertia(5.0, 0.1, 0.1, 0.5)}
    </inertial>
    <visual>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><box size="0.08 0.08 0.5"/></geometry>
      <material name="planar_grey"/>
    </visual>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 {PLANAR2_SHOULDER_HEIGHT}" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="100" velocity="10"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.22 0 0.01" rpy="0 0 0"/>
      <mass value="2.0"/>
      {_box_inertia(2.0, 0.5, 0.05, 0.05)}
    </inertial>
    <visual>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <geometry><box size="0.5 0.05 0.05"/></geometry>
      <material name="planar_blue"/>
    </visual>
    <collision>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <geometry><box size="0.5 0.05 0.05"/></geometry>
    </collision>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="{PLANAR2_LINK_LENGTHS[0]} 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="100" velocity="10"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.18 0 -0.005" rpy="0 0 0"/>
      <mass value="1.0"/>
      {_box_inertia(1.0, 0.4, 0.03, 0.03)}
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.035" length="0.06"/></geometry>
      <material name="planar_orange"/>
    </visual>
    <visual>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <geometry><box size="0.4 0.03 0.03"/></geometry>
      <material name="planar_orange"/>
    </visual>
    <collision>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <geometry><box size="0.4 0.03 0.03"/></geometry>
    </collision>
  </link>
</robot>
"""

_SPECS: dict[str, RobotSpec] = {
    # Two joints about +y: the arm moves in the vertical x–z plane (y = 0). q = 0 points the
    # arm along +x; a positive angle turns it downwards. Home: elbow up, the tip 0.69 m in
    # front of and 0.16 m below the shoulder (tip at about (0.688, 0, 0.341)).
    "planar2": RobotSpec(
        name="planar2",
        urdf=_PLANAR2_URDF,
        tool_link="link2",
        tool_offset=(PLANAR2_LINK_LENGTHS[1], 0.0, 0.0),
        tool_radius=0.02,
        tool_mass=0.1,
        joint_damping=0.5,
        home=(-0.4, 1.4),
    ),
    # The flange of lbr_iiwa_link_7 is at z = 0.045 m of its frame (mesh extent); the tip
    # centre is 0.06 m past it. Home: bent posture, tool pointing down.
    "iiwa7": RobotSpec(
        name="iiwa7",
        urdf="kuka_iiwa/model.urdf",
        tool_link="lbr_iiwa_link_7",
        tool_offset=(0.0, 0.0, 0.105),
        tool_radius=0.01,
        tool_mass=0.1,
        joint_damping=0.5,
        home=(0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0),
    ),
    # Fingers locked 0.02 m open; the fingertips end at z = 0.112 m of panda_hand, the tip
    # centre is on the gripper axis 0.135 m from the hand frame. Home: the "ready" pose.
    "panda": RobotSpec(
        name="panda",
        urdf="franka_panda/panda.urdf",
        tool_link="panda_hand",
        tool_offset=(0.0, 0.0, 0.135),
        tool_radius=0.01,
        tool_mass=0.1,
        joint_damping=0.5,
        home=(0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785),
        locked_joints=(("panda_finger_joint1", 0.02), ("panda_finger_joint2", 0.02)),
    ),
}

#: Names accepted by :func:`make_robot_spec`.
ROBOT_NAMES: tuple[str, ...] = ("planar2", "iiwa7", "panda")


def make_robot_spec(name: str) -> RobotSpec:
    """The named robot spec; ``ValueError`` listing :data:`ROBOT_NAMES` for an unknown name.

    * ``planar2``: two revolute joints about +y (links 0.5 m and 0.42 m to the tip centre,
      2 kg and 1 kg, shoulder on a 0.5 m pedestal); the tip moves in the plane y = 0.
    * ``iiwa7``: KUKA LBR iiwa 7 from ``pybullet_data`` (``kuka_iiwa/model.urdf``), tip 0.06 m
      past the flange.
    * ``panda``: Franka Panda from ``pybullet_data`` (``franka_panda/panda.urdf``), fingers
      locked, tip between the fingers. Its URDF inertias are placeholders (0.1 kg·m² on
      every axis of every link); they are used as given so model and simulator agree.

    All three have B₀ = 0.5 N·m·s/rad on every joint.
    """
    try:
        return _SPECS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown robot {name!r}; valid choices: {', '.join(ROBOT_NAMES)}"
        ) from None


def robot_from_urdf(
    urdf: str | Path,
    tool_link: str,
    tool_offset: tuple[float, float, float],
    tool_radius: float = 0.01,
    tool_mass: float = 0.1,
    joint_damping: float | tuple[float, ...] = 0.0,
    home: tuple[float, ...] | None = None,
    name: str = "custom",
) -> RobotSpec:
    """A spec for a user's own fixed-base arm of revolute joints (validated).

    Parameters
    ----------
    urdf: path of the URDF (relative paths are taken from the current directory), or URDF
        text starting with ``"<"``.
    tool_link, tool_offset, tool_radius, tool_mass, joint_damping, home, name:
        as in :class:`RobotSpec`.

    Raises
    ------
    ValueError
        If the file does not exist or is not a URDF; ``tool_link`` is not one of its links;
        a joint is neither revolute, continuous nor fixed (this includes a floating base);
        a movable joint is not on the chain from the base to ``tool_link``;
        ``tool_radius`` ≤ 0 or ``tool_mass`` < 0; ``joint_damping`` or ``home`` has the
        wrong length.
    """
    text = str(urdf)
    if not text.lstrip().startswith("<"):
        path = Path(text).expanduser()
        if not path.is_file():
            raise ValueError(f"URDF file {str(path)!r} does not exist")
        text = str(path.resolve())
    spec = RobotSpec(
        name=name,
        urdf=text,
        tool_link=tool_link,
        tool_offset=tool_offset,
        tool_radius=tool_radius,
        tool_mass=tool_mass,
        joint_damping=joint_damping,
        home=home,
    )
    spec.home_vector()  # validates the URDF, the damping length and the home length
    return spec
