"""Shape maps from meshes through the GL path: orthographic front and back renders.

:func:`render_mesh` rasterises a :class:`TriangleMesh` twice with the camera of
:func:`~server.scene.builders.mesh.fit_view`: once keeping the nearest surface (depth test
``<``), for its unit normal and depth, and once keeping the farthest (``>``, the depth
cleared to 0), for the back depth. Both passes draw into 4× multisampled float32 targets
(GL 3.3 guarantees 4 samples, so every driver gives the same coverage steps) resolved by a
blit: the resolved alpha is the covered fraction of each pixel, in quarters, and the other
channels are the average over the covered samples once divided by it. Outputs larger than
:data:`TILE_PX` are drawn tile by tile, so GL memory stays bounded and any size fits
the renderbuffers GL 3.3 guarantees (1024²).

:func:`build_mesh_shape` renders and builds (server/scene/builders/mesh.py). It takes the
mesh already decoded (server/storage/meshes.py ``decode_mesh``): render depends on scene
only, and the caller, which holds the bytes, decodes them first.

The program is inline rather than in ``web/shaders``: it rasterises geometry on the server
only (the browser draws shape maps, never meshes), so it is not part of the shared source.
It is written in the same common subset and assembled by the same assembler.
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from server.render.context import compile_assembled
from server.render.glsl import assemble
from server.render.readback import read_rgba
from server.scene.builders.base import BuildError, Built, Progress, report_progress
from server.scene.builders.mesh import (
    MeshParams,
    MeshView,
    TriangleMesh,
    build_from_render,
    fit_view,
)

__all__ = ["SAMPLES", "TILE_PX", "MeshRender", "build_mesh_shape", "render_mesh"]

SAMPLES = 4
TILE_PX = 1024

_VERTEX = """\
// a_position: pixels, x right and y up from the target's bottom-left corner, z toward the viewer
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
uniform vec4 u_tile;   // the tile's corner (x, y) and size (w, h) in pixels
uniform vec2 u_depth;  // z of the plane before the mesh, and the depth range in pixels
// not centroid: llvmpipe then samples off the pixel centre even inside (0.4 px depth error)
out vec3 v_normal;
out float v_depth;

void main() {
    vec2 ndc = (a_position.xy - u_tile.xy) / u_tile.zw * 2.0 - 1.0;
    v_depth = u_depth.x - a_position.z;
    v_normal = a_normal;
    gl_Position = vec4(ndc, v_depth / u_depth.y * 2.0 - 1.0, 1.0);
}
"""
_FRAGMENT = """\
in vec3 v_normal;
in float v_depth;
out vec4 o_color;

void main() {
    float len = length(v_normal);
    vec3 n = len > 0.0 ? v_normal / len : vec3(0.0, 0.0, 1.0);
    // the side of a face that the viewer sees is its outside, whichever way it is wound
    o_color = vec4(gl_FrontFacing ? n.xy : -n.xy, v_depth, 1.0);
}
"""


@dataclass(frozen=True)
class MeshRender:
    """What :func:`render_mesh` reads back, all float32 of shape (rows, cols[, ch]).

    Attributes
    ----------
    normals : ndarray of shape (rows, cols, 3)
        Front unit normal in the camera frame (x right, y up, z toward the viewer), row 0
        = top; the mean over covered samples at edges (so at most unit length), 0 outside.
    front_depth, back_depth : ndarray of shape (rows, cols)
        Pixels along the view from a plane before the mesh to the nearest and the farthest
        surface (mean over covered samples), 0 outside.
    coverage : ndarray of shape (rows, cols)
        Covered fraction of each pixel, a multiple of 1 / SAMPLES.
    """

    normals: np.ndarray
    front_depth: np.ndarray
    back_depth: np.ndarray
    coverage: np.ndarray


def _vertex_data(mesh: TriangleMesh, view: MeshView) -> tuple[np.ndarray, float, float]:
    """Interleaved GL positions and camera-frame normals; the near plane's z and the depth
    range (one pixel of room on either side)."""
    scene = view.to_scene(mesh.vertices)
    positions = np.stack([scene[:, 0], view.rows - scene[:, 1], scene[:, 2]], axis=-1)
    normals = np.asarray(mesh.normals, dtype=np.float64) @ view.basis.T
    near = float(scene[:, 2].max()) + 1.0
    span = near - float(scene[:, 2].min()) + 1.0
    return np.hstack([positions, normals]).astype(np.float32), near, span


def _check_mesh(mesh: TriangleMesh) -> None:
    vertices, faces, normals = mesh.vertices, mesh.faces, mesh.normals
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) == 0:
        raise BuildError("mesh", f"expected vertices of shape (V, 3), got {vertices.shape}")
    if normals.shape != vertices.shape:
        raise BuildError("mesh", f"expected normals of shape {vertices.shape}, got {normals.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise BuildError("mesh", f"expected faces of shape (F, 3), got {faces.shape}")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise BuildError("mesh", "face indices out of range")


def _draw_tiles(
    ctx: moderngl.Context,
    vao: moderngl.VertexArray,
    view: MeshView,
    back: bool,
    progress: Progress | None,
) -> np.ndarray:
    """One pass over every tile: ``(rows, cols, 4)`` resolved RGBA, row 0 = top."""
    tile = min(TILE_PX, max(view.rows, view.cols))
    colour = ctx.renderbuffer((tile, tile), 4, samples=SAMPLES, dtype="f4")
    depth = ctx.depth_renderbuffer((tile, tile), samples=SAMPLES)
    msaa = ctx.framebuffer([colour], depth)
    resolved_colour = ctx.renderbuffer((tile, tile), 4, dtype="f4")
    resolved = ctx.framebuffer([resolved_colour])
    out = np.zeros((view.rows, view.cols, 4), dtype=np.float32)
    corners = [(x, y) for y in range(0, view.rows, tile) for x in range(0, view.cols, tile)]
    previous = ctx.fbo or ctx.detect_framebuffer()  # None: the default framebuffer
    try:
        ctx.depth_func = ">" if back else "<"
        for done, (x0, y0) in enumerate(corners):
            width, height = min(tile, view.cols - x0), min(tile, view.rows - y0)
            msaa.viewport = resolved.viewport = (0, 0, width, height)
            msaa.use()
            msaa.clear(0.0, 0.0, 0.0, 0.0, depth=0.0 if back else 1.0)
            vao.program["u_tile"] = (x0, y0, width, height)
            vao.render(moderngl.TRIANGLES)
            ctx.copy_framebuffer(resolved, msaa)
            # GL rows count up from y0, so the tile's top row is scene row rows - y0 - height
            block = read_rgba(resolved)[tile - height :, :width]
            out[view.rows - y0 - height : view.rows - y0, x0 : x0 + width] = block
            report_progress(progress, (done + 1) / len(corners), "rasterising")
    finally:
        ctx.depth_func = "<"
        # releasing the bound framebuffer would leave moderngl rebinding a dead one
        previous.use()
        for obj in (msaa, resolved, colour, depth, resolved_colour):
            obj.release()
    return out


def _unpremultiply(values: np.ndarray, coverage: np.ndarray) -> np.ndarray:
    safe = np.where(coverage > 0.0, coverage, 1.0)
    return np.where(coverage > 0.0, values / safe, 0.0).astype(np.float32)


def render_mesh(
    ctx: moderngl.Context,
    mesh: TriangleMesh,
    view: MeshView,
    progress: Progress | None = None,
) -> MeshRender:
    """Render a mesh's front and back orthographically into float32 buffers.

    Parameters
    ----------
    ctx : moderngl.Context
        Current on the calling thread.
    mesh : TriangleMesh
    view : MeshView
        From :func:`~server.scene.builders.mesh.fit_view`; gives the output size.
    progress : Progress, optional

    Returns
    -------
    MeshRender

    Raises
    ------
    BuildError
        Malformed mesh arrays (``mesh``).
    """
    _check_mesh(mesh)
    data, near, span = _vertex_data(mesh, view)
    program = compile_assembled(
        ctx,
        assemble("mesh.vert", "gl33", {"mesh.vert": _VERTEX}),
        assemble("mesh.frag", "gl33", {"mesh.frag": _FRAGMENT}),
        "mesh",
    )
    vbo = ctx.buffer(data.tobytes())
    ibo = ctx.buffer(np.asarray(mesh.faces, dtype=np.uint32).tobytes())
    vao = ctx.vertex_array(
        program, [(vbo, "3f 3f", "a_position", "a_normal")], index_buffer=ibo, index_element_size=4
    )
    program["u_depth"] = (near, span)
    ctx.enable(moderngl.DEPTH_TEST)
    try:
        front = _draw_tiles(ctx, vao, view, False, _scaled(progress, 0.0, 0.5))
        back = _draw_tiles(ctx, vao, view, True, _scaled(progress, 0.5, 0.5))
    finally:
        ctx.disable(moderngl.DEPTH_TEST)
        for obj in (vao, vbo, ibo, program):
            obj.release()
    coverage = front[..., 3]
    normals = np.concatenate([front[..., :2], np.zeros_like(front[..., :1])], axis=-1)
    normals = _unpremultiply(normals, coverage[..., None])
    normals[..., 2] = np.sqrt(np.maximum(0.0, 1.0 - np.sum(normals[..., :2] ** 2, axis=-1)))
    normals[coverage == 0.0] = 0.0
    return MeshRender(
        normals=normals,
        front_depth=_unpremultiply(front[..., 2], coverage),
        back_depth=_unpremultiply(back[..., 2], back[..., 3]),
        coverage=coverage.copy(),
    )


def _scaled(progress: Progress | None, start: float, share: float) -> Progress | None:
    """``progress`` for one part of the work: fractions mapped into [start, start + share]."""
    if progress is None:
        return None
    return lambda fraction, what: progress(start + share * fraction, what)


def build_mesh_shape(
    mesh: TriangleMesh,
    params: MeshParams,
    ctx: moderngl.Context,
    progress: Progress | None = None,
) -> Built:
    """Build a shape map from a decoded mesh: fit the camera, render, convert.

    Parameters
    ----------
    mesh : TriangleMesh
        From :func:`server.storage.meshes.decode_mesh` (pass ``allow_open`` and
        ``crease_deg`` from ``params``).
    params : MeshParams
    ctx : moderngl.Context
        Current on this thread: the renderer's, or one the caller made with
        :func:`~server.render.context.create_context` (the CLI). Not made here: creating
        a context makes it current, and releasing it then breaks the context the thread
        had (GL_INVALID_OPERATION, then crashes).
    progress : Progress, optional

    Returns
    -------
    Built
        The shape map of ``params``' size; ``report`` also has ``scale_px`` (pixels per
        mesh unit).

    Raises
    ------
    BuildError
        ``mesh`` open while ``params.open_surfaces`` is 'refuse', projected to a point or
        covering no pixel; ``params.margin_px`` leaving no room.
    """
    if not mesh.closed and params.open_surfaces == "refuse":
        raise BuildError("mesh", "not a closed surface; open_surfaces='front_only' accepts it")
    view = fit_view(mesh.vertices, params)
    buffers = render_mesh(ctx, mesh, view, _scaled(progress, 0.0, 0.9))
    built = build_from_render(
        buffers.normals,
        buffers.front_depth,
        buffers.back_depth if mesh.closed else None,
        buffers.coverage,
        params,
        _scaled(progress, 0.9, 0.1),
    )
    return Built(shape=built.shape, report={**built.report, "scale_px": view.scale_px})
