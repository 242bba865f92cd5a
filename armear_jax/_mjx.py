"""`mujoco.mjx`, imported without the two "Failed to import warp" lines it prints on machines without NVIDIA
Warp (an optional GPU backend we do not use). Any other output of the import passes through unchanged."""

from __future__ import annotations

import contextlib
import io
import sys

_WARP_NOTICES = ("Failed to import warp:", "Failed to import mujoco_warp:")

_captured = io.StringIO()
with contextlib.redirect_stdout(_captured):
    from mujoco import mjx  # noqa: E402
for _line in _captured.getvalue().splitlines(keepends=True):
    if not _line.startswith(_WARP_NOTICES):
        sys.stdout.write(_line)

__all__ = ["mjx"]
