"""HTML pages (jinja2, autoescaped): the share page ``/d/{id}`` and the HTML export.

Until the browser viewer exists, both show the server's render. The export is one file
that makes no network request: the render and every image are ``data:`` URIs, the
document is JSON in a ``<script type="application/json">`` (escaped by ``tojson``), and
a Content-Security-Policy forbids any fetch. Every user string goes through escaping.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Mapping
from pathlib import Path

import jinja2

from server.scene.model import Document

TEMPLATES = Path(__file__).parent / "templates"
_environment = jinja2.Environment(
    loader=jinja2.FileSystemLoader(TEMPLATES),
    autoescape=True,
    undefined=jinja2.StrictUndefined,
    keep_trailing_newline=True,
)


def data_uri(png: bytes) -> str:
    """A ``data:image/png;base64,…`` URI."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def share_page(document: Document, render_src: str, api_path: str) -> str:
    """The share page: title, the render (``render_src``), the layers, export links."""
    return _environment.get_template("share.html").render(
        document=document, render_src=render_src, api_path=api_path
    )


def export_html(document: Document, png: bytes, images: Mapping[str, bytes]) -> str:
    """The self-contained HTML export: render, document JSON and images inlined."""
    payload = {
        "document": json.loads(document.model_dump_json()),
        "images": {key: data_uri(data) for key, data in sorted(images.items())},
    }
    return _environment.get_template("export.html").render(
        document=document, render_src=data_uri(png), payload=payload
    )
