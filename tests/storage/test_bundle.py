"""Tests for server/storage/bundle.py: the .mock3d zip of document.json and PNG images."""

import hashlib
import io
import json
import re
import zipfile

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from server.scene.model import Background, Canvas, Document, Layer
from server.storage.bundle import BundleError, BundleImageTooLargeError, read_bundle, write_bundle
from server.storage.codecs import encode_png


def _document(**changes):
    layers = [
        Layer(id="a", channels={"shape": "s", "albedo": "paint"}),
        Layer(id="b", channels={"shape": "s"}),
    ]
    fields = {
        "id": "d1",
        "title": "café ☕",
        "canvas": Canvas(width=4, height=3),
        "background": Background(image="bg"),
        "layers": layers,
    }
    return Document(**(fields | changes))


def _images():
    rng = np.random.default_rng(0)
    return {
        "s": rng.integers(0, 65536, (3, 4, 4), np.uint16),
        "paint": rng.integers(0, 256, (3, 4, 3), np.uint8),
        "bg": rng.integers(0, 256, (3, 4), np.uint8),
        "unused": rng.integers(0, 256, (2, 2), np.uint8),
    }


def _bundle_bytes(document=None, images=None):
    buffer = io.BytesIO()
    write_bundle(buffer, document or _document(), _images() if images is None else images)
    return buffer.getvalue()


def _members(data):
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def _zip(members):
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return buffer.getvalue()


def _with_document(value):
    """A valid bundle whose document.json is replaced by ``value`` (str, or JSON-dumped)."""
    members = _members(_bundle_bytes())
    text = value if isinstance(value, str) else json.dumps(value)
    return _zip(members | {"document.json": text.encode("utf-8")})


def _document_json():
    return json.loads(_members(_bundle_bytes())["document.json"])


def test_bundle_round_trips(tmp_path):
    """read(write(doc, images)) gives the re-keyed document and equal arrays; inputs unchanged."""
    document, images = _document(), _images()
    before = {key: array.copy() for key, array in images.items()}
    stored = write_bundle(tmp_path / "doc.mock3d", document, images)
    read, arrays = read_bundle(tmp_path / "doc.mock3d")
    assert read == stored and stored.title == "café ☕"
    assert stored.layers[0].channels["shape"] == stored.layers[1].channels["shape"]
    old_key = {new: old for old, new in _key_mapping(document, stored).items()}
    assert set(arrays) == set(old_key) and len(arrays) == 3
    for key, array in arrays.items():
        original = images[old_key[key]]
        assert array.dtype == original.dtype and array.shape == original.shape
        assert_array_equal(array, original)
    assert document == _document()
    assert all(np.array_equal(images[key], before[key]) for key in before)


def _key_mapping(document, stored):
    pairs = [(document.background.image, stored.background.image)]
    for old, new in zip(document.layers, stored.layers, strict=True):
        pairs += [(old.channels[kind], new.channels[kind]) for kind in old.channels]
    return dict(pairs)


def test_write_bundle_names_images_by_sha256():
    """Each image member is images/<sha256 of its bytes>.png, and the document uses those keys."""
    members = _members(_bundle_bytes())
    names = {name for name in members if name != "document.json"}
    assert names == {f"images/{hashlib.sha256(members[n]).hexdigest()}.png" for n in names}
    keys = Document.model_validate_json(members["document.json"]).image_keys()
    assert {f"images/{key}.png" for key in keys} == names


def test_write_bundle_skips_unreferenced_images():
    """An image the document does not reference is not written."""
    unused = encode_png(_images()["unused"])
    assert unused not in _members(_bundle_bytes()).values()


def test_write_bundle_stores_equal_images_once():
    """Two keys with equal arrays share one member."""
    images = _images() | {"paint": np.zeros((3, 4), np.uint8), "bg": np.zeros((3, 4), np.uint8)}
    stored = write_bundle(io.BytesIO(), _document(), images)
    assert stored.background.image == stored.layers[0].channels["albedo"]
    assert len(_members(_bundle_bytes(images=images))) == 1 + 2


def test_write_bundle_writes_sorted_indented_utf8_json():
    """document.json is UTF-8 (not ASCII-escaped) JSON with sorted keys and indentation."""
    raw = _members(_bundle_bytes())["document.json"]
    value = json.loads(raw.decode("utf-8"))
    assert (
        raw.decode("utf-8")
        == json.dumps(value, sort_keys=True, indent=2, ensure_ascii=False) + "\n"
    )
    assert "café ☕".encode() in raw


def test_write_bundle_is_deterministic():
    """The same document and images give the same bundle bytes."""
    assert _bundle_bytes() == _bundle_bytes()


def test_write_bundle_of_read_bundle_is_identical():
    """Writing what was read reproduces the bundle byte for byte."""
    first = _bundle_bytes()
    document, images = read_bundle(first)
    assert _bundle_bytes(document, images) == first


def test_write_bundle_refuses_missing_images(tmp_path):
    """Missing images are named, and nothing is written at the path."""
    images = {key: array for key, array in _images().items() if key not in ("bg", "s")}
    with pytest.raises(BundleError, match="^images missing for keys: bg, s$"):
        write_bundle(tmp_path / "doc.mock3d", _document(), images)
    assert list(tmp_path.iterdir()) == []


def test_write_bundle_keeps_old_file_on_error(tmp_path):
    """An image that cannot be encoded leaves the old bundle as it was, with no temporary."""
    path = tmp_path / "doc.mock3d"
    path.write_bytes(b"old")
    with pytest.raises(BundleError, match=r"^images\['bg'\] cannot be written: array: must"):
        write_bundle(path, _document(), _images() | {"bg": np.zeros((3, 4), np.float32)})
    assert path.read_bytes() == b"old" and len(list(tmp_path.iterdir())) == 1


@pytest.mark.parametrize("kind", ["bytes", "file", "path"])
def test_read_bundle_accepts_bytes_files_and_paths(tmp_path, kind):
    """A bundle reads the same from bytes, a binary file object or a path."""
    data = _bundle_bytes()
    (tmp_path / "doc.mock3d").write_bytes(data)
    source = {"bytes": data, "file": io.BytesIO(data), "path": str(tmp_path / "doc.mock3d")}[kind]
    assert read_bundle(source)[0] == read_bundle(data)[0]


def test_read_bundle_refuses_non_zip_data():
    """Bytes that are not a zip are refused."""
    with pytest.raises(BundleError, match=r"^not a .mock3d bundle \(not a zip file\)$"):
        read_bundle(b"PK but not really a zip")


def test_read_bundle_refuses_missing_document():
    """A zip without document.json is refused."""
    with pytest.raises(BundleError, match=r"no document\.json"):
        read_bundle(_zip({"readme.txt": b"hi"}))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('{"id": ', "not valid JSON: Expecting value"),
        ('{"id": NaN}', "NaN is not a JSON number"),
        ('{"id": "a", "id": "b"}', "repeated keys 'id'"),
        ("[1, 2]", "must hold a JSON object, not list"),
    ],
)
def test_read_bundle_refuses_invalid_json(text, message):
    """Malformed JSON, NaN, repeated keys and non-objects are refused."""
    with pytest.raises(BundleError, match=message):
        read_bundle(_with_document(text))


def test_read_bundle_refuses_non_utf8_document():
    """document.json must be UTF-8."""
    members = _members(_bundle_bytes()) | {"document.json": '{"title": "é"}'.encode("latin-1")}
    with pytest.raises(BundleError, match="not UTF-8"):
        read_bundle(_zip(members))


@pytest.mark.parametrize(
    ("path", "value", "field"),
    [
        (("canvas", "width"), 0, "canvas.width"),
        (("layers", 0, "channels", "glow"), "x", "layers.0.channels.glow.[key]"),
        (("colour",), "red", "colour"),
    ],
)
def test_read_bundle_refuses_invalid_fields(path, value, field):
    """A document that fails validation is refused with the field path in the message."""
    document = _document_json()
    target = document
    for part in path[:-1]:
        target = target[part]
    target[path[-1]] = value
    with pytest.raises(BundleError, match=re.escape(f"not a valid document: {field}: ")):
        read_bundle(_with_document(document))


@pytest.mark.parametrize(
    ("version", "message"), [(2, "unsupported schema_version 2;"), (None, "has no schema_version")]
)
def test_read_bundle_refuses_other_schema_versions(version, message):
    """Only schema_version 1 is read; a missing one is refused too."""
    document = _document_json()
    del document["schema_version"]
    if version is not None:
        document["schema_version"] = version
    with pytest.raises(BundleError, match=message):
        read_bundle(_with_document(document))


def test_read_bundle_refuses_missing_images():
    """A referenced image that is not in the zip is named."""
    members = _members(_bundle_bytes())
    shape_key = _document_json()["layers"][0]["channels"]["shape"]
    del members[f"images/{shape_key}.png"]
    with pytest.raises(BundleError, match=f"^bundle lacks images for keys: {shape_key}$"):
        read_bundle(_zip(members))


def test_read_bundle_refuses_corrupt_images():
    """An image whose bytes do not hash to its name is named as corrupt."""
    members = _members(_bundle_bytes())
    name = next(name for name in sorted(members) if name.startswith("images/"))
    members[name] = encode_png(np.zeros((1, 1), np.uint8))
    with pytest.raises(BundleError, match=f"image '{name}' is corrupt or misnamed"):
        read_bundle(_zip(members))


def test_read_bundle_refuses_damaged_zip_members():
    """A flipped byte inside a stored image fails the zip's CRC and names the member."""
    data = bytearray(_bundle_bytes())
    members = _members(bytes(data))
    name = next(name for name in sorted(members) if name.startswith("images/"))
    data[data.index(members[name]) + 40] ^= 0x01
    with pytest.raises(BundleError, match=f"member '{name}' cannot be read: Bad CRC-32"):
        read_bundle(bytes(data))


def test_read_bundle_refuses_undecodable_images():
    """An image member that hashes right but is not a PNG is refused, naming it."""
    document = _document_json()
    key = hashlib.sha256(b"not a png").hexdigest()
    document["background"]["image"] = key
    members = _members(_with_document(document)) | {f"images/{key}.png": b"not a png"}
    with pytest.raises(BundleError, match=f"image 'images/{key}.png' cannot be decoded"):
        read_bundle(_zip(members))


@pytest.mark.parametrize(
    "name", ["../evil.png", "/etc/evil", "images/../../evil", "..\\evil", "C:evil"]
)
def test_read_bundle_refuses_unsafe_member_paths(name):
    """Members with absolute paths or '..' are refused before anything is read."""
    members = _members(_bundle_bytes()) | {name: b"x"}
    with pytest.raises(BundleError, match="unsafe path"):
        read_bundle(_zip(members))


def test_read_bundle_refuses_duplicate_members():
    """A member name that appears twice is ambiguous and refused."""
    buffer = io.BytesIO(_bundle_bytes())
    with pytest.warns(UserWarning, match="Duplicate name"):
        with zipfile.ZipFile(buffer, "a") as archive:
            archive.writestr("document.json", b"{}")
    with pytest.raises(BundleError, match="'document.json' appears twice"):
        read_bundle(buffer.getvalue())


def test_read_bundle_refuses_oversized_bundles():
    """The sum of declared uncompressed sizes is bounded before anything is inflated."""
    with pytest.raises(BundleError, match="the limit is 100 bytes"):
        read_bundle(_bundle_bytes(), max_total_bytes=100)


def test_read_bundle_refuses_oversized_images():
    """Each image's pixel count is bounded (3x4 = 12 pixels > 11)."""
    with pytest.raises(BundleImageTooLargeError, match="cannot be decoded: image is 4x3"):
        read_bundle(_bundle_bytes(), max_pixels=11)


@pytest.mark.parametrize("limit", ["max_pixels", "max_total_bytes"])
@pytest.mark.parametrize("value", [0, -1, 2.5, True])
def test_read_bundle_refuses_bad_limits(limit, value):
    """The limits must be positive integers, named in the error."""
    with pytest.raises(ValueError, match=f"^{limit}: must be a positive integer"):
        read_bundle(_bundle_bytes(), **{limit: value})
