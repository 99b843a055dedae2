"""Content hashes of files (the manifests' and the reports' provenance)."""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

_CHUNK = 1 << 20


@functools.lru_cache(maxsize=4096)
def _file_digest(path: str, _mtime_ns: int, _size: int, _inode: int) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while chunk := handle.read(_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def file_hash(path: Path) -> str:
    """SHA-256 of a file's bytes (cached per process by path, size, mtime and inode)."""
    stat = path.stat()
    return _file_digest(str(path), stat.st_mtime_ns, stat.st_size, stat.st_ino)
