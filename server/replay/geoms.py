"""MuJoCo geoms as plain, viser-independent visuals, and body poses from stored qpos.

Built once per model: each visible geom becomes a :class:`GeomVisual` (its shape, size,
colour and pose in its body's frame, and for meshes and capsules the triangles). The
replay then only moves one frame per body, with poses from ``mj_forward``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import mujoco
import numpy as np

logger = logging.getLogger(__name__)

VISIBLE_GROUPS = (0, 1, 2)
"""Geom groups MuJoCo's viewer shows by default; groups 3-5 are collision or helper geoms."""

_PLANE_DEFAULT_HALF = 20.0  # half-size of a plane MuJoCo declares infinite (size 0)

_G = mujoco.mjtGeom
KINDS = {
    int(_G.mjGEOM_PLANE): "plane",
    int(_G.mjGEOM_SPHERE): "sphere",
    int(_G.mjGEOM_CAPSULE): "capsule",
    int(_G.mjGEOM_ELLIPSOID): "ellipsoid",
    int(_G.mjGEOM_CYLINDER): "cylinder",
    int(_G.mjGEOM_BOX): "box",
    int(_G.mjGEOM_MESH): "mesh",
}


@dataclass(frozen=True, eq=False)
class GeomVisual:
    """One drawable geom, in the frame of the body it belongs to.

    Attributes:
        geom_id: Index in the model.
        body_id: Body the geom moves with (0: the world, static).
        kind: ``"plane"``, ``"sphere"``, ``"capsule"``, ``"ellipsoid"``, ``"cylinder"``,
            ``"box"`` or ``"mesh"``.
        size: ``(3,)`` MuJoCo's ``geom_size`` (half-sizes; plane: half-extents, 0 made finite).
        rgba: ``(4,)`` colour in ``[0, 1]``: the material's if the geom has one, else its own.
        pos: ``(3,)`` position in the body frame.
        quat: ``(4,)`` orientation in the body frame, ``wxyz``.
        vertices: ``(V, 3)`` float32 triangles' corners for meshes and capsules, else ``None``.
        faces: ``(F, 3)`` uint32 vertex indices, counter-clockwise seen from outside.
    """

    geom_id: int
    body_id: int
    kind: str
    size: np.ndarray
    rgba: np.ndarray
    pos: np.ndarray
    quat: np.ndarray
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None

    @property
    def rgb255(self) -> tuple[int, int, int]:
        """The colour as 0-255 integers, as viser takes it."""
        r, g, b = (np.clip(self.rgba[:3], 0.0, 1.0) * 255).round().astype(int)
        return int(r), int(g), int(b)

    @property
    def opacity(self) -> float:
        return float(np.clip(self.rgba[3], 0.0, 1.0))


def lathe(profile: np.ndarray, segments: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Revolve a profile about ``z`` into a closed triangle mesh.

    Args:
        profile: ``(k, 2)`` points ``(radius, z)`` from the bottom to the top, ``z``
            non-decreasing (a radius of 0 closes the mesh at that end).
        segments: Points per ring.

    Returns:
        ``(k * segments, 3)`` float32 vertices and ``(2 (k - 1) segments, 3)`` uint32 faces,
        wound counter-clockwise seen from outside.
    """
    phi = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    radius, height = profile[:, 0:1], profile[:, 1:2]
    vertices = np.stack(
        [radius * np.cos(phi), radius * np.sin(phi), np.repeat(height, segments, axis=1)],
        axis=-1,
    ).reshape(-1, 3)
    ring = np.arange(profile.shape[0] - 1)[:, None] * segments
    j = np.arange(segments)[None, :]
    a, b = ring + j, ring + (j + 1) % segments  # ring i, segments j and j + 1
    c, d = b + segments, a + segments  # the same on ring i + 1
    # (a, b, c): along +phi, then up; phi-hat x z-hat points outward.
    faces = np.concatenate([np.stack([a, b, c], -1), np.stack([a, c, d], -1)]).reshape(-1, 3)
    return vertices.astype(np.float32), faces.astype(np.uint32)


def capsule_mesh(
    radius: float, half_length: float, rings: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """A capsule along ``z``: a cylinder of ``2 half_length`` capped by two hemispheres."""
    theta = np.linspace(-np.pi / 2, 0.0, rings + 1)
    bottom = np.stack([radius * np.cos(theta), -half_length + radius * np.sin(theta)], axis=1)
    top = np.stack([radius * np.cos(-theta[::-1]), half_length - radius * np.sin(theta[::-1])], 1)
    return lathe(np.concatenate([bottom, top]))


def _mesh_arrays(model: mujoco.MjModel, mesh_id: int) -> tuple[np.ndarray, np.ndarray]:
    v0, nv = int(model.mesh_vertadr[mesh_id]), int(model.mesh_vertnum[mesh_id])
    f0, nf = int(model.mesh_faceadr[mesh_id]), int(model.mesh_facenum[mesh_id])
    vertices = np.asarray(model.mesh_vert[v0 : v0 + nv], dtype=np.float32)
    faces = np.asarray(model.mesh_face[f0 : f0 + nf], dtype=np.uint32)
    return vertices, faces


def geom_rgba(model: mujoco.MjModel, geom_id: int) -> np.ndarray:
    """A geom's flat colour: its material's ``rgba`` if it has a material, else its own."""
    mat = int(model.geom_matid[geom_id])
    rgba = model.mat_rgba[mat] if 0 <= mat < model.nmat else model.geom_rgba[geom_id]
    return np.array(rgba, dtype=np.float64)


def model_geoms(model: mujoco.MjModel) -> list[GeomVisual]:
    """The visible geoms of a model (groups 0-2, alpha > 0, supported types)."""
    visuals = []
    for g in range(model.ngeom):
        kind = KINDS.get(int(model.geom_type[g]))
        rgba = geom_rgba(model, g)
        if kind is None:
            logger.debug("geom %d: type %d is not drawn", g, model.geom_type[g])
            continue
        if int(model.geom_group[g]) not in VISIBLE_GROUPS or rgba[3] <= 0.0:
            continue
        size = np.array(model.geom_size[g], dtype=np.float64)
        vertices = faces = None
        if kind == "plane":
            size[:2] = np.where(size[:2] > 0, size[:2], _PLANE_DEFAULT_HALF)
        elif kind == "capsule":
            vertices, faces = capsule_mesh(size[0], size[1])
        elif kind == "mesh":
            vertices, faces = _mesh_arrays(model, int(model.geom_dataid[g]))
        visuals.append(
            GeomVisual(
                geom_id=g,
                body_id=int(model.geom_bodyid[g]),
                kind=kind,
                size=size,
                rgba=rgba,
                pos=np.array(model.geom_pos[g], dtype=np.float64),
                quat=np.array(model.geom_quat[g], dtype=np.float64),
                vertices=vertices,
                faces=faces,
            )
        )
    return visuals


def forward_poses(model: mujoco.MjModel, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every body's world pose at every qpos row, from ``mj_forward``.

    Args:
        model: The model (read only; a fresh ``MjData`` is used, so this is thread safe).
        qpos: ``(n, nq)`` generalized positions.

    Returns:
        ``xpos`` ``(n, nbody, 3)`` and ``xquat`` ``(n, nbody, 4)`` (``wxyz``), MuJoCo's
        ``data.xpos`` and ``data.xquat`` after ``mj_forward`` on each row.
    """
    qpos = np.asarray(qpos, dtype=np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise ValueError(f"qpos must be (n, {model.nq}), got {qpos.shape}")
    data = mujoco.MjData(model)
    xpos = np.empty((qpos.shape[0], model.nbody, 3))
    xquat = np.empty((qpos.shape[0], model.nbody, 4))
    for i, row in enumerate(qpos):
        data.qpos[:] = row
        mujoco.mj_forward(model, data)
        xpos[i] = data.xpos
        xquat[i] = data.xquat
    return xpos, xquat


def bounds(model: mujoco.MjModel, geoms: list[GeomVisual]) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned ``(low, high)`` corners of the non-plane geoms at ``qpos0`` (rough)."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    points = [
        data.geom_xpos[v.geom_id] + sign * float(model.geom_rbound[v.geom_id])
        for v in geoms
        if v.kind != "plane"
        for sign in (-1.0, 1.0)
    ]
    if not points:
        return np.full(3, -0.5), np.full(3, 0.5)
    stacked = np.array(points)
    return stacked.min(axis=0), stacked.max(axis=0)
