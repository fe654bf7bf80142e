"""Shared fixtures: strict floating point for every test."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _strict_floats() -> Iterator[None]:
    """Turn numpy's silent NaN/inf production into errors (underflow to 0 is benign)."""
    old = np.seterr(all="raise", under="ignore")
    try:
        yield
    finally:
        np.seterr(**old)
