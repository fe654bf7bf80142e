"""The mesh builder over HTTP: an OBJ, glTF or GLB file in, a shape map out.

``POST /shape-maps/mesh`` (multipart ``mesh`` and ``params``, a JSON object of
MeshParams) answers the 16-bit shape map as PNG; ``POST
/documents/{id}/layers/{layer}/shape-maps/mesh`` stores it as the layer's shape map. The
mesh is decoded within the byte and face limits (server/storage/meshes.py) and rendered on
the GL worker (503 where the service has no OpenGL, or its queue is full).
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, File, Response, UploadFile

from server.api.deps import LayerId, RendererDep, SettingsDep, StoreDep, WritableDep
from server.api.edits import find_layer
from server.api.errors import WRITE_ERRORS, ApiProblem, problems
from server.api.rendering import RenderService
from server.api.routes.shapemaps import PNG, Params, parse_params, store_built
from server.api.settings import Settings
from server.api.uploads import read_file
from server.scene.builders.base import BuildError, Built, output_image
from server.scene.builders.mesh import MeshParams
from server.scene.model import Layer
from server.storage.codecs import encode_png
from server.storage.meshes import MAX_MESH_BYTES, MeshError, decode_mesh

router = APIRouter(tags=["shape maps"])
MeshFile = Annotated[UploadFile, File(description="an OBJ, glTF (buffers embedded) or GLB mesh")]
ERRORS = problems(413, 422, 503)
DESCRIPTION = (
    "Renders the mesh orthographically on the GL path: the front's normals give the field, "
    "back minus front the thickness, coverage the domain (4× multisampled). `params` "
    "(MeshParams, a JSON object): "
    + "; ".join(
        f"`{name}`: {info.description or ''}" for name, info in MeshParams.model_fields.items()
    )
)


def _build(mesh: UploadFile, params: str, settings: Settings, renderer: RenderService) -> Built:
    parsed = parse_params(MeshParams, params)
    data = read_file(mesh, "form.mesh", min(settings.max_import_bytes, MAX_MESH_BYTES))
    try:
        decoded = decode_mesh(
            data, allow_open=parsed.open_surfaces == "front_only", crease_deg=parsed.crease_deg
        )
        return renderer.build_mesh(decoded, parsed)
    except MeshError as error:
        raise ApiProblem(422, "unbuildable", str(error), field="form.mesh") from error
    except BuildError as error:
        field = "form.mesh" if error.where == "mesh" else f"form.{error.where}"
        raise ApiProblem(422, "unbuildable", str(error), field=field) from error


@router.post(
    "/shape-maps/mesh",
    response_class=Response,
    responses={**PNG, **ERRORS},
    summary="Build with mesh",
    description=DESCRIPTION,
)
def build_mesh(
    mesh: MeshFile, settings: SettingsDep, renderer: RendererDep, params: Params = "{}"
) -> Response:
    """A shape map from a mesh, as a 16-bit PNG."""
    built = _build(mesh, params, settings, renderer)
    return Response(encode_png(output_image(built, "shape")), media_type="image/png")


@router.post(
    "/documents/{document_id}/layers/{layer_id}/shape-maps/mesh",
    responses={**WRITE_ERRORS, **ERRORS},
    summary="Build with mesh into a layer",
    description=DESCRIPTION + "\n\nStores the shape map as the layer's (a new version).",
    tags=["shape maps", "layers"],
)
def build_mesh_into_layer(
    layer_id: LayerId,
    record: WritableDep,
    mesh: MeshFile,
    store: StoreDep,
    settings: SettingsDep,
    renderer: RendererDep,
    response: Response,
    params: Params = "{}",
) -> Layer:
    """A shape map from a mesh, stored as the layer's shape map."""
    find_layer(record.document, layer_id)
    built = _build(mesh, params, settings, renderer)
    return store_built(built, ("shape",), layer_id, record, store, response)
