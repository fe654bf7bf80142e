"""Storage errors: what can go wrong reading or writing images, as ValueErrors."""

from __future__ import annotations


class ImageDecodeError(ValueError):
    """Bytes that cannot be decoded into an image (not an image, truncated, corrupt)."""


class ImageTooLargeError(ImageDecodeError):
    """An image whose header declares more pixels than allowed."""


class UnsupportedFormatError(ImageDecodeError):
    """Bytes whose signature is not PNG, JPEG or WebP."""


class ImageEncodeError(ValueError):
    """An array that cannot be written as PNG; ``argument`` names the offending parameter."""

    def __init__(self, argument: str, message: str) -> None:
        super().__init__(f"{argument}: {message}")
        self.argument = argument
