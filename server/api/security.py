"""Edit tokens, document ids and the instance API key (DESIGN.md §10).

An edit token is 256 random bits (URL-safe base64). The server keeps only its SHA-256
digest, so a leaked database gives no write access; a fast hash is enough because the
token has full entropy (no dictionary to try). Document ids carry 128 random bits:
an unlisted document is readable by whoever knows its id, and nobody can guess one.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets

TOKEN_BYTES = 32
ID_BYTES = 16


def new_token() -> str:
    """A fresh edit token (43 URL-safe characters)."""
    return secrets.token_urlsafe(TOKEN_BYTES)


def new_document_id() -> str:
    """A fresh, unguessable document id (22 URL-safe characters)."""
    return secrets.token_urlsafe(ID_BYTES)


def token_digest(token: str) -> str:
    """The stored form of a token: its SHA-256, lowercase hex."""
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


def token_matches(token: str | None, digest: str) -> bool:
    """Whether ``token`` is the one whose digest is ``digest`` (constant time)."""
    if token is None:
        return False
    return hmac.compare_digest(token_digest(token), digest)


def key_matches(given: str | None, expected: str) -> bool:
    """Whether the API key ``given`` equals ``expected`` (constant time)."""
    if given is None:
        return False
    return hmac.compare_digest(given.encode("utf-8"), expected.encode("utf-8"))
