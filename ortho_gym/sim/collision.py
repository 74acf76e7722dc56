"""Build PyBullet bodies from plain-data :class:`~ortho_gym.surfaces.base.CollisionSpec`.

Surfaces describe their collision geometry without importing pybullet; this module turns
that description into a body (collision shape plus a matching visual shape) in a given
physics client.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from ortho_gym.surfaces.base import CollisionSpec

#: Geometry kinds :func:`create_body` accepts.
BODY_KINDS: tuple[str, ...] = ("box", "sphere", "cylinder", "mesh")
#: Largest mesh PyBullet accepts through its command buffer (``B3_MAX_NUM_INDICES``, 2¹⁹
#: indices, i.e. 174 762 triangles; measured: 518 616 indices load, 525 696 fail).
MAX_MESH_INDICES = 524_288
#: Largest number of mesh vertices PyBullet accepts (``B3_MAX_NUM_VERTICES``, 2¹⁷).
MAX_MESH_VERTICES = 131_072


def _check_positive(kind: str, name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{kind} collision spec: {name}={value!r} must be a finite number > 0 (m)")


#: Vertex and index lists handed to PyBullet, by mesh content (see :func:`_mesh_data`).
_MESH_LISTS: dict[bytes, tuple[list[list[float]], list[int]]] = {}
#: The same lists by the identity of an immutable spec's vertex array and index tuple (kept
#: alive here, so their ids are not reused): a mesh made once (a panel's) is not validated
#: and hashed again at every world.
_MESH_OBJECTS: dict[tuple[int, int], tuple[np.ndarray, tuple, tuple[list, list]]] = {}


def _mesh_data(spec: CollisionSpec) -> tuple[list[list[float]], list[int]]:
    """Validated vertex list (N×3, m) and flat triangle index list of a mesh spec.

    PyBullet 3.2.7's ``createCollisionShape``/``createVisualShape`` leak two references to
    every vertex list, the vertex list of lists and the index list they are given (about
    25 MB per call for the default panel mesh). The lists are therefore built once per
    distinct mesh content and reused, so building the same mesh again costs nothing; each
    distinct mesh stays in memory for the life of the process.
    """
    if spec.vertices is None:
        raise ValueError("mesh collision spec: vertices=None, expected an (N, 3) array (m)")
    known = _MESH_OBJECTS.get((id(spec.vertices), id(spec.indices)))
    if known is not None and known[0] is spec.vertices and known[1] is spec.indices:
        return known[2]  # the very arrays validated before (a read-only array, a tuple)
    vertices = np.asarray(spec.vertices, dtype=float)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or vertices.shape[0] < 3:
        raise ValueError(
            f"mesh collision spec: vertices of shape {vertices.shape} must be (N, 3) with N >= 3"
        )
    if not np.isfinite(vertices).all():
        raise ValueError("mesh collision spec: vertices must all be finite")
    if vertices.shape[0] > MAX_MESH_VERTICES:
        raise ValueError(
            f"mesh collision spec: {vertices.shape[0]} vertices exceed PyBullet's limit of "
            f"{MAX_MESH_VERTICES}; use a coarser mesh"
        )
    indices = spec.indices
    if len(indices) > MAX_MESH_INDICES:
        raise ValueError(
            f"mesh collision spec: {len(indices)} indices ({len(indices) // 3} triangles) exceed "
            f"PyBullet's limit of {MAX_MESH_INDICES} indices; use a coarser mesh"
        )
    if len(indices) == 0 or len(indices) % 3 != 0:
        raise ValueError(
            f"mesh collision spec: {len(indices)} indices must be a non-zero multiple of 3 "
            "(3 per triangle)"
        )
    index_array = np.asarray(indices, dtype=np.int64)
    bad = index_array[(index_array < 0) | (index_array >= vertices.shape[0])]
    if bad.size:
        raise ValueError(
            f"mesh collision spec: index {int(bad[0])} out of range [0, {vertices.shape[0] - 1}]"
        )
    key = hashlib.blake2b(
        np.ascontiguousarray(vertices).tobytes() + index_array.tobytes(), digest_size=20
    ).digest()
    cached = _MESH_LISTS.get(key)
    if cached is None:
        cached = (vertices.tolist(), index_array.tolist())
        _MESH_LISTS[key] = cached
    if isinstance(spec.vertices, np.ndarray) and not spec.vertices.flags.writeable:
        if isinstance(spec.indices, tuple):  # immutable: the same objects, the same mesh
            _MESH_OBJECTS[(id(spec.vertices), id(spec.indices))] = (
                spec.vertices, spec.indices, cached
            )
    return cached


def create_body(
    client: BulletClient,
    spec: CollisionSpec,
    mass: float = 0.0,
    collision: bool = True,
    visual: bool = True,
) -> int:
    """Create a body with the collision geometry and a matching visual shape of ``spec``.

    Parameters
    ----------
    client : BulletClient
        The physics client that owns the body.
    spec : CollisionSpec
        Geometry (m, in the body frame), pose and colour of the body.
    mass : float
        Body mass in kg; 0 (the default) makes a static body. Meshes are static concave
        triangle meshes (``GEOM_FORCE_CONCAVE_TRIMESH``) and must have mass 0.

    Returns
    -------
    int
        The PyBullet body unique id.

    Raises
    ------
    ValueError
        For an unknown ``kind`` (valid: :data:`BODY_KINDS`), non-positive dimensions,
        malformed mesh data, a mesh too large for PyBullet, a non-zero mesh mass, or
        neither a collision nor a visual shape requested.
    """
    if not (collision or visual):
        raise ValueError("create_body: collision=False and visual=False leaves no shape")
    if not (math.isfinite(mass) and mass >= 0.0):
        raise ValueError(f"mass={mass!r} must be a finite number >= 0 (kg)")
    kind = spec.kind
    col_args: dict[str, object]
    vis_args: dict[str, object]
    if kind == "box":
        for axis, h in zip("xyz", spec.half_extents, strict=True):
            _check_positive(kind, f"half_extents[{axis}]", h)
        col_args = {"shapeType": pybullet.GEOM_BOX, "halfExtents": list(spec.half_extents)}
        vis_args = dict(col_args)
    elif kind == "sphere":
        _check_positive(kind, "radius", spec.radius)
        col_args = {"shapeType": pybullet.GEOM_SPHERE, "radius": spec.radius}
        vis_args = dict(col_args)
    elif kind == "cylinder":
        _check_positive(kind, "radius", spec.radius)
        _check_positive(kind, "height", spec.height)
        # Collision shapes take ``height``, visual shapes ``length`` (same meaning).
        col_args = {"shapeType": pybullet.GEOM_CYLINDER, "radius": spec.radius}
        vis_args = dict(col_args, length=spec.height)
        col_args["height"] = spec.height
    elif kind == "mesh":
        if mass != 0.0:
            raise ValueError(f"mass={mass!r}: a concave triangle mesh must be static (mass 0)")
        vertices, indices = _mesh_data(spec)
        col_args = {
            "shapeType": pybullet.GEOM_MESH,
            "vertices": vertices,
            "indices": indices,
            "flags": pybullet.GEOM_FORCE_CONCAVE_TRIMESH,
        }
        vis_args = {"shapeType": pybullet.GEOM_MESH, "vertices": vertices, "indices": indices}
    else:
        raise ValueError(f"collision spec kind={kind!r} is not one of {BODY_KINDS}")
    col = client.createCollisionShape(**col_args) if collision else -1
    if visual:
        vis = client.createVisualShape(rgbaColor=list(spec.rgba), **vis_args)
    else:
        # Without a visual shape PyBullet draws the collision shape; give it an invisible one.
        vis = client.createVisualShape(
            pybullet.GEOM_SPHERE, radius=1e-6, rgbaColor=[0.0, 0.0, 0.0, 0.0]
        )
    if (collision and col < 0) or vis < 0:
        raise RuntimeError(f"PyBullet could not create the {kind} shape (ids {col}, {vis})")
    return int(
        client.createMultiBody(
            baseMass=mass,
            baseCollisionShapeIndex=col,
            baseVisualShapeIndex=vis,
            basePosition=list(spec.pose.position),
            baseOrientation=list(spec.pose.orientation),
        )
    )
