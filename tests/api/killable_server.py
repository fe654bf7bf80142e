"""``mock3d`` that SIGKILLs itself in the middle of its first blob write (for test_kill).

The blob store writes a temporary file, fsyncs it and renames it into place; this
launcher kills the process at that fsync, when the temporary file holds the upload's
bytes and the rename has not happened: the worst moment for a half-written blob.
"""

from __future__ import annotations

import os
import signal
import sys

from server.cli import main

_real_fsync = os.fsync


def _fsync_then_die(fd: int) -> None:
    path = os.readlink(f"/proc/self/fd/{fd}")
    if f"{os.sep}blobs{os.sep}" in path and os.path.basename(path).startswith("."):
        os.kill(os.getpid(), signal.SIGKILL)
    _real_fsync(fd)


if __name__ == "__main__":
    os.fsync = _fsync_then_die
    sys.exit(main(sys.argv[1:]))
