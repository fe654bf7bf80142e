"""The shared migration list (server/storage/migrations.py): released SQL stays as it was."""

from __future__ import annotations

import hashlib

import pytest

from server.storage.migrations import statements

#: SHA-256 of each released migration's statements, per dialect: a migration that has
#: run somewhere must never change (append a new one instead)
RELEASED = {
    (1, "sqlite"): "4e4bbf50f0c4685b9eac4c6421f9c310f548fd17b843d64b0c4ea5da69152833",
    (1, "postgresql"): "8761499b31ffc1fbd4c7dc1d30fff68a581cc91c264a0d3c185668a29c5e0482",
}


@pytest.mark.parametrize(("target", "dialect"), sorted(RELEASED))
def test_migrations_released_sql_is_unchanged(target, dialect):
    """Each released migration renders to the very statements it had when released."""
    text = "\n".join(statements(target, dialect))
    assert hashlib.sha256(text.encode()).hexdigest() == RELEASED[target, dialect]
