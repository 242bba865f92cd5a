"""Where downloaded-at-setup models live, and file digests (shared by vision and ASR; no heavy imports)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def model_cache() -> Path:
    """``$ARMEAR_MODELS``, else ``$XDG_CACHE_HOME/armear_jax/models`` (default ``~/.cache/armear_jax/models``)."""
    if os.environ.get("ARMEAR_MODELS"):
        return Path(os.environ["ARMEAR_MODELS"])
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "armear_jax" / "models"


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file, read in blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            digest.update(block)
    return digest.hexdigest()
