"""Marked blocks in generated Markdown (READMEs) and their atomic write, for the table generators at the edges."""

from __future__ import annotations

import os
from pathlib import Path


def write_atomic(path, text: str) -> bool:
    """Write `text` to `path` through a temporary file and a rename, so a kill leaves the old file or the new one,
    never half of one. Returns False (and writes nothing) when the file already holds exactly `text`."""
    path = Path(path)
    if path.is_file() and path.read_text() == text:
        return False
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return True


def replace_block(text: str, start: str, end: str, body: str) -> str | None:
    """`text` with what stands between the one `start` marker and the one `end` marker after it replaced by
    `body` (on lines of its own); None when the markers are missing. ValueError when either appears more than
    once or they come in the wrong order."""
    if start not in text and end not in text:
        return None
    if text.count(start) != 1 or text.count(end) != 1 or text.index(start) > text.index(end):
        raise ValueError(f"expected one {start} before one {end}")
    head, rest = text.split(start, 1)
    return head + start + "\n" + body + "\n" + end + rest.split(end, 1)[1]
