"""Uploaded meshes: OBJ, glTF or GLB bytes decoded into a :class:`TriangleMesh`.

The format is sniffed from the bytes, never taken from a file name: GLB by its ``glTF``
magic, glTF by its JSON object, OBJ by its first statement. Decoding is trimesh's, with
materials and textures skipped (no image is decoded) and no resolver, so nothing outside
the bytes is ever read: a glTF must carry its buffers as ``data:`` URIs. The scene graph
is flattened with its transforms; points and lines are ignored.

Limits are checked as early as they can be: the byte count first; for OBJ the ``f``
lines before parsing; for every format the faces of the flattened scene, instances
counted, before anything is concatenated. Positions are merged (texture seams and
normal splits do not open a surface), degenerate faces dropped, and the surface is
checked for closure: the thickness of a shape map is back minus front depth, which only
a watertight surface has, so open or non-manifold meshes are refused unless
``allow_open`` (they then get thickness 0). Normals are recomputed from the geometry, smooth
across edges flatter than ``crease_deg`` and split along sharper ones (and at corners
such as a cone's apex); a file's own normals are not used.
"""

from __future__ import annotations

import io
import json
from typing import Literal

import numpy as np
import trimesh
from scipy import sparse  # type: ignore[import-untyped]

from server.scene.builders.mesh import TriangleMesh

__all__ = [
    "MAX_COORDINATE",
    "MAX_FACES",
    "MAX_MESH_BYTES",
    "MeshError",
    "decode_mesh",
    "sniff_mesh_format",
]

MAX_MESH_BYTES = 64 << 20
MAX_FACES = 2_000_000
#: Largest coordinate accepted: beyond it, edge products overflow float64 (a mesh's unit is
#: free, the camera scales it to the output anyway).
MAX_COORDINATE = 1e12
MeshFormat = Literal["obj", "gltf", "glb"]

_OBJ_STATEMENTS = frozenset(
    b"v vt vn vp f l p o g s mg usemtl mtllib cstype deg curv surf call csh".split()
)
_SNIFF_BYTES = 4096


class MeshError(ValueError):
    """Mesh bytes that cannot be used: not a mesh, empty, too large, not finite or open."""


def sniff_mesh_format(data: bytes) -> MeshFormat:
    """The format of mesh bytes, from their content.

    Raises
    ------
    MeshError
        The bytes are none of OBJ, glTF (JSON) or GLB.

    Examples
    --------
    >>> sniff_mesh_format(b"# cube\\nv 0 0 0\\n")
    'obj'
    """
    if data[:4] == b"glTF":
        return "glb"
    head = data[:_SNIFF_BYTES].removeprefix(b"\xef\xbb\xbf").lstrip()
    if head[:1] == b"{":
        return "gltf"
    if b"\0" not in head:
        for line in head.splitlines():
            words = line.split()
            if not words or words[0].startswith(b"#"):
                continue
            if words[0] in _OBJ_STATEMENTS:
                return "obj"
            break
    raise MeshError("mesh: not an OBJ, glTF or GLB file (its content matches none of them)")


def _check_gltf_buffers(data: bytes) -> None:
    try:
        header = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise MeshError(f"mesh: cannot decode the glTF file: not JSON ({error})") from None
    buffers = header.get("buffers", []) if isinstance(header, dict) else None
    if not isinstance(buffers, list):
        raise MeshError("mesh: cannot decode the glTF file: 'buffers' is not a list")
    for buffer in buffers:
        uri = buffer.get("uri", "") if isinstance(buffer, dict) else ""
        if not str(uri).startswith("data:"):
            raise MeshError(
                f"mesh: the glTF file refers to an external file ({str(uri)[:80]!r}); upload a "
                "GLB or a glTF with its buffers embedded as data: URIs"
            )


def _load(data: bytes, kind: MeshFormat) -> trimesh.Scene:
    if kind == "gltf":
        _check_gltf_buffers(data)
    try:
        # no resolver and no materials: nothing but these bytes is read, no image decoded
        return trimesh.load_scene(
            io.BytesIO(data), file_type=kind, process=False, skip_materials=True
        )
    except Exception as error:  # trimesh's loaders raise whatever their parsing hits
        raise MeshError(f"mesh: cannot decode the {kind.upper()} file: {error}") from None


def _flatten(scene: trimesh.Scene, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of every triangle mesh instance in ``scene``, transformed."""
    instances = []
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        geometry = scene.geometry.get(name)
        if isinstance(geometry, trimesh.Trimesh) and len(geometry.faces) > 0:
            instances.append((np.asarray(transform, dtype=np.float64), geometry))
    count = sum(len(geometry.faces) for _, geometry in instances)
    if count == 0:
        raise MeshError("mesh: the file has no faces (no triangle or polygon)")
    if count > max_faces:
        raise MeshError(
            f"mesh: {count} faces (instances counted), more than the limit of {max_faces}"
        )
    vertices, faces, base = [], [], 0
    for transform, geometry in instances:
        points = np.asarray(geometry.vertices, dtype=np.float64)
        with np.errstate(over="ignore", invalid="ignore"):  # checked by the caller
            vertices.append(points @ transform[:3, :3].T + transform[:3, 3])
        faces.append(np.asarray(geometry.faces, dtype=np.int64) + base)
        base += len(points)
    return np.concatenate(vertices), np.concatenate(faces)


def _edge_defects(mesh: trimesh.Trimesh) -> tuple[int, int]:
    """Edges on a boundary (one face) and non-manifold edges (more than two faces)."""
    edges = np.sort(np.asarray(mesh.faces)[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    keys = edges[:, 0].astype(np.int64) * len(mesh.vertices) + edges[:, 1]
    _, counts = np.unique(keys, return_counts=True)
    return int(np.sum(counts == 1)), int(np.sum(counts > 2))


def _clean(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    """Merge equal positions, drop degenerate faces and unused vertices."""
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    points = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
    doubled_area = np.linalg.norm(
        np.cross(points[:, 1] - points[:, 0], points[:, 2] - points[:, 0]), axis=-1
    )
    size = float(np.ptp(points.reshape(-1, 3), axis=0).max())
    mesh.update_faces(doubled_area > (1e-12 * size) ** 2)
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise MeshError("mesh: every face is degenerate (no face has an area)")
    return mesh


def _open_message(boundary: int, shared: int) -> str:
    parts = []
    if boundary:
        parts.append(f"{boundary} edges on a boundary (an open surface)")
    if shared:
        parts.append(f"{shared} non-manifold edges (shared by more than two faces)")
    return (
        f"mesh: not a closed surface ({' and '.join(parts)}); the thickness is back minus front "
        "depth, which needs a watertight mesh (open_surfaces='front_only' builds the field "
        "with thickness 0)"
    )


def _patches(mesh: trimesh.Trimesh, crease_deg: float) -> np.ndarray:
    """Label of each face: faces joined across edges where they meet at less than
    ``crease_deg`` share a label."""
    count = len(mesh.faces)
    pairs = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    # faces wound against each other meet at ~180°: they never share a patch
    pairs = pairs[np.asarray(mesh.face_adjacency_angles) < np.radians(crease_deg)]
    graph = sparse.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), (count, count))
    return np.asarray(sparse.csgraph.connected_components(graph, directed=False)[1])


def _smooth_normals(
    mesh: trimesh.Trimesh, crease_deg: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices, faces and normals, vertices split between the patches of :func:`_patches`,
    each with the angle-weighted mean normal of its patch's faces around it."""
    faces = np.asarray(mesh.faces, dtype=np.int64)
    positions = np.asarray(mesh.vertices, dtype=np.float64)
    keys = np.repeat(_patches(mesh, crease_deg).astype(np.int64), 3) * len(positions)
    unique, corner = np.unique(keys + faces.ravel(), return_inverse=True)
    points = positions[faces]
    cross = np.cross(points[:, 1] - points[:, 0], points[:, 2] - points[:, 0])
    unit = cross / np.linalg.norm(cross, axis=-1, keepdims=True)
    # weighted by the angle at each corner, so that how a face is split into triangles
    # does not matter (a box's corner normal is the mean of its three faces' normals)
    ahead, behind = points[:, [1, 2, 0]] - points, points[:, [2, 0, 1]] - points
    angle = np.arctan2(
        np.linalg.norm(np.cross(ahead, behind), axis=-1), np.sum(ahead * behind, axis=-1)
    )
    weighted = (angle[..., None] * unit[:, None, :]).reshape(-1, 3)
    sums = np.stack(
        [np.bincount(corner, weighted[:, axis], len(unique)) for axis in range(3)], axis=-1
    )
    length = np.linalg.norm(sums, axis=-1, keepdims=True)
    smooth = sums / np.where(length > 0.0, length, 1.0)
    # a patch that wraps around a vertex (a cone's apex) averages its faces into a normal
    # that none of them has; corners whose mean leans past the crease angle from their own
    # face, or whose faces cancel, take the face's normal instead
    lean = np.sum(smooth[corner].reshape(-1, 3, 3) * unit[:, None, :], axis=-1)
    cancelled = (length[corner, 0] == 0.0).reshape(-1, 3)
    own = (lean < np.cos(np.radians(crease_deg)) - 1e-9) | cancelled
    index = corner.reshape(-1, 3).copy()
    index[own] = len(unique) + np.arange(np.count_nonzero(own))
    vertices = np.concatenate([positions[unique % len(positions)], points[own]])
    normals = np.concatenate([smooth, np.broadcast_to(unit[:, None, :], points.shape)[own]])
    used, index = np.unique(index, return_inverse=True)
    return vertices[used], index.reshape(-1, 3), normals[used]


def decode_mesh(
    data: bytes,
    *,
    allow_open: bool = False,
    crease_deg: float = 30.0,
    max_bytes: int = MAX_MESH_BYTES,
    max_faces: int = MAX_FACES,
) -> TriangleMesh:
    """Decode OBJ, glTF or GLB bytes into a triangle mesh ready to render.

    Parameters
    ----------
    data : bytes
        The file's content; its format is sniffed (:func:`sniff_mesh_format`).
    allow_open : bool
        Accept meshes that are not closed (``closed`` is then False); otherwise they are
        refused, since their thickness is undefined.
    crease_deg : float in [0, 180]
        Faces meeting at less than this angle share smooth normals.
    max_bytes, max_faces : int
        Limits on the size of ``data`` and on the faces of the flattened scene (after
        polygons are triangulated and instances counted).

    Returns
    -------
    TriangleMesh

    Raises
    ------
    MeshError
        Empty or too many bytes, not a mesh format, undecodable, no faces, too many faces,
        non-finite or huge positions, or (without ``allow_open``) an open or non-manifold surface;
        the message says which.
    """
    if not data:
        raise MeshError("mesh: the file is empty (0 bytes)")
    if len(data) > max_bytes:
        raise MeshError(f"mesh: {len(data)} bytes, more than the limit of {max_bytes}")
    kind = sniff_mesh_format(data)
    if kind == "obj":
        # every "f" line is at least one face: refuse before parsing what cannot pass
        statements = data.count(b"\nf ") + data.startswith(b"f ")
        if statements > max_faces:
            raise MeshError(
                f"mesh: at least {statements} faces, more than the limit of {max_faces}"
            )
    vertices, faces = _flatten(_load(data, kind), max_faces)
    if not np.all(np.isfinite(vertices)):
        raise MeshError("mesh: some vertex positions are not finite (NaN or infinity)")
    if np.abs(vertices).max() > MAX_COORDINATE:
        raise MeshError(f"mesh: vertex coordinates beyond ±{MAX_COORDINATE:g}; scale the mesh down")
    mesh = _clean(vertices, faces)
    boundary, shared = _edge_defects(mesh)
    closed = boundary == 0 and shared == 0
    if not closed and not allow_open:
        raise MeshError(_open_message(boundary, shared))
    vertices, faces, normals = _smooth_normals(mesh, crease_deg)
    return TriangleMesh(vertices=vertices, faces=faces, normals=normals, closed=closed)
