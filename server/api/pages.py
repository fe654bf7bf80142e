"""HTML pages (jinja2, autoescaped): the share page ``/d/{id}`` and the offline HTML export.

Both are the ``<mock3d-viewer>`` of ``web/viewer/`` with the server's render as its poster
(the picture where WebGL2 is missing), and the same panel: the lights, the effect toggles,
the inspection menu. The share page loads the viewer's modules from ``/static`` through
the import map; the export carries them, the shaders and the images inline (`server.api.esm`)
and a Content-Security-Policy that forbids every fetch. A private document's share page
carries the document inline too, since a browser sends no token with the viewer's fetches.
Every user string goes through escaping: jinja2's autoescape in markup, ``tojson`` in
scripts.
"""

from __future__ import annotations

import base64
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jinja2
from jinja2.utils import htmlsafe_json_dumps
from markupsafe import Markup, escape

from server.api.assets import import_map, shader_programs
from server.api.esm import inline_import_map
from server.scene.model import Document, Light, PointLight
from server.webroot import assets_root

__all__ = [
    "EXPORT_CSP",
    "Share",
    "data_uri",
    "editor_page",
    "export_html",
    "share_page",
    "start_page",
]

TEMPLATES = Path(__file__).parent / "templates"
_environment = jinja2.Environment(
    loader=jinja2.FileSystemLoader(TEMPLATES),
    autoescape=True,
    undefined=jinja2.StrictUndefined,
    keep_trailing_newline=True,
)
#: the modules the export inlines: the element and the page's wiring (and all they import)
EXPORT_ENTRIES = ("viewer/element.js", "viewer/share.js")
#: Chromium needs ``data:`` in script-src for modules imported from data: URLs (the import
#: map's), and 'unsafe-inline' for the inline import map, classic and module scripts; the
#: poster is a data: image and the viewer's PNG download a blob: URL; nothing is fetched
EXPORT_CSP = (
    "default-src 'none'; script-src 'unsafe-inline' data:; style-src 'unsafe-inline'; "
    "img-src data: blob:; connect-src 'none'"
)
EFFECTS = (
    ("shadows", "Shadows"),
    ("ao", "Ambient occlusion"),
    ("specular", "Specular highlights"),
    ("reflection", "Reflection"),
    ("refraction", "Refraction"),
)
VIEWS = (
    ("none", "Off: the relit image"),
    ("field", "Field as colour"),
    ("arrows", "Field as arrows"),
    ("heights", "Heights of the selected light"),
    ("shadows", "Shadow mask of the selected light"),
    ("ao", "Ambient occlusion"),
)


@dataclass(frozen=True)
class Share:
    """What the share page of one document links: the URLs as this request sees them."""

    api_path: str  # /api/v1/documents/{id}
    poster: str  # the render: a URL, or a data: URI (private documents)
    origin: str  # scheme://host[:port] of this server, for the embed snippet
    private: bool


def data_uri(png: bytes) -> str:
    """A ``data:image/png;base64,…`` URI."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _number(value: float, decimals: int) -> str:
    """``value`` rounded as the page's script writes it (``12.5``, ``90``, never ``-0``)."""
    text = f"{value:.{decimals}f}"
    if "." in text:
        text = text.rstrip("0").removesuffix(".")
    return "0" if text == "-0" else text


def describe_light(light: Light) -> str:
    """A light's position as the readout shows it (``describeLight`` in share.js)."""
    if isinstance(light, PointLight):
        x, y, z = (_number(v, 1) for v in light.position)
        return f"x {x}, y {y}, z {z} px"
    wx, wy, wz = light.direction
    elevation = math.degrees(math.atan2(wz, math.hypot(wx, wy)))
    toward = ", ".join(_number(v, 2) for v in light.direction)
    return f"toward {toward} (elevation {_number(elevation, 0)}°)"


def _effects(document: Document) -> list[tuple[str, str, bool]]:
    render = document.render
    on = {
        "shadows": render.shadows,
        "ao": render.ao != "off",
        "specular": render.specular,
        "reflection": render.reflection,
        "refraction": render.refraction,
    }
    return [(name, label, on[name]) for name, label in EFFECTS]


def _channel_views(document: Document) -> list[tuple[str, list[tuple[str, str]]]]:
    """Per layer (front first, as a layer list reads), its channels as inspection views."""
    return [
        (
            f"Layer {layer.name or layer.id}",
            [(f"channel:{layer.id}:{kind}", f"{kind} channel") for kind in sorted(layer.channels)],
        )
        for layer in reversed(document.layers)
    ]


def _payload(document: Document, images: Mapping[str, bytes]) -> dict[str, Any]:
    """The document and its images (base64 PNGs) for ``viewer.load`` (share.js reads it)."""
    encoded = {key: base64.b64encode(png).decode("ascii") for key, png in sorted(images.items())}
    return {"document": json.loads(document.model_dump_json()), "images": encoded}


def _context(document: Document, poster: str) -> dict[str, Any]:
    title = document.title or "Untitled"
    canvas = document.canvas
    return {
        "document": document,
        "title": title,
        "poster": poster,
        "alt": f"{title}: a relightable image",
        "aspect": canvas.width / canvas.height,
        "lights": [(light.kind, describe_light(light)) for light in document.lights],
        "effects": _effects(document),
        "views": VIEWS,
        "channel_views": _channel_views(document),
    }


def embed_snippet(document: Document, share: Share) -> str:
    """The HTML another page pastes to show this document: the viewer's import map (its
    modules import npm packages by bare name), the element's module and the element."""
    base = share.origin.rstrip("/")
    imports = {name: base + url for name, url in import_map()["imports"].items()}
    title = document.title or "Untitled"
    attributes = {
        "src": base + share.api_path,
        "poster": base + share.poster,
        "alt": f"{title}: a relightable image",
    }
    element = " ".join(f'{name}="{escape(value)}"' for name, value in attributes.items())
    scripts = (
        f'<script type="importmap">{_json_for_script({"imports": imports})}</script>\n'
        f'<script type="module" src="{escape(base)}/static/viewer/element.js"></script>\n'
    )
    return f"{scripts}<mock3d-viewer {element}></mock3d-viewer>\n"


def _json_for_script(value: Any) -> str:
    """JSON safe inside a <script> (as jinja2's ``tojson``: ``<>&'`` as ``\\u`` escapes)."""
    return str(htmlsafe_json_dumps(value))


def share_page(document: Document, share: Share, images: Mapping[str, bytes] | None) -> str:
    """The share page. ``images`` (the document's PNGs by key) is given for a private
    document: the page then carries the document inline and the viewer loads it from there.
    """
    api = share.api_path
    downloads = [
        (".mock3d bundle", f"{api}/export.mock3d", f"{document.id}.mock3d"),
        ("Offline HTML", f"{api}/export.html", f"{document.id}.html"),
        ("PNG, the server's render", share.poster, f"{document.id}.png"),
    ]
    return _environment.get_template("share.html").render(
        **_context(document, share.poster),
        src=None if images is not None else api,
        private=share.private,
        import_map=import_map(),
        payload=_payload(document, images) if images is not None else None,
        embed=None if share.private else embed_snippet(document, share),
        downloads=None if share.private else downloads,
    )


def export_html(document: Document, png: bytes, images: Mapping[str, bytes]) -> str:
    """The offline HTML file: the viewer's modules, the shaders, the document and its images
    inlined; the server's render as the poster. It makes no network request."""
    css = (assets_root() / "web" / "viewer" / "share.css").read_text(encoding="utf-8")
    return _environment.get_template("export.html").render(
        **_context(document, data_uri(png)),
        src=None,
        csp=Markup(EXPORT_CSP),  # a constant; quotes kept readable
        css=Markup(css),  # our own file, not user input
        import_map=inline_import_map(EXPORT_ENTRIES),
        shaders=shader_programs(),
        payload=_payload(document, images),
    )


def start_page() -> str:
    """The start page ``/`` (web/editor/start.js fills it from the API and the browser's
    stored tokens)."""
    return _environment.get_template("start.html").render(import_map=import_map())


def editor_page(document_id: str) -> str:
    """The editor of document ``document_id`` (web/editor/editor.js)."""
    return _environment.get_template("editor.html").render(
        import_map=import_map(), document_id=document_id
    )
