"""Crash-safe file replacement: a reader (or the next start after a kill) sees the old content or the new
content, never a mix. Used for the parameter and mission stores."""
from __future__ import annotations

import os
from pathlib import Path


def remove_stale_temporaries(path: Path | str) -> int:
    """Remove the temporary files write_atomic left beside path (and beside its siblings named path + suffix,
    e.g. a backup copy) when a kill interrupted it before the rename: their targets are intact. The number
    removed; an unreadable folder removes none."""
    path = Path(path)
    n = 0
    try:
        for stale in path.parent.glob(f".{path.name}*.tmp"):
            stale.unlink(missing_ok=True)
            n += 1
    except OSError:
        pass
    return n


def write_atomic(path: Path | str, data: bytes) -> None:
    """Write data to path atomically: a temporary file in the same directory, fsync, rename over the target,
    fsync of the directory (so the rename itself survives a power cut). On an OSError (a full disk, a file-size
    limit) the temporary file is removed and the error raised: the target keeps its old content."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        try:
            view = memoryview(data)
            while view:
                n = os.write(fd, view)
                view = view[n:]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError:  # a full disk or a file-size limit: the old file stays, and no partial temporary file
        tmp.unlink(missing_ok=True)
        raise
    try:
        dfd = os.open(path.parent, os.O_RDONLY)
    except OSError:  # pragma: no cover - some filesystems do not open directories
        return
    try:
        os.fsync(dfd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(dfd)
