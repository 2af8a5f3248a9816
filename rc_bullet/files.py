"""Files that are never half-written, and checked on the way back in.

Atomic writes (a reader sees the old file or the new one), directories assembled under a
hidden sibling and renamed into place (an interrupted build leaves nothing that loads), and
manifests with a SHA-256 of every file (a truncated or altered file is named when read).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any


def umask_mode() -> int:
    """The file mode a plain ``open(..., "w")`` would give (mkstemp's 0600 is too tight)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a synced temporary sibling and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, umask_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json(path: str | os.PathLike, data: Any) -> None:
    """Atomically write ``data`` as indented JSON."""
    atomic_write(path, (json.dumps(data, indent=1, sort_keys=True) + "\n").encode())


def sha256_file(path: str | os.PathLike) -> str:
    """The SHA-256 hex digest of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@contextlib.contextmanager
def assembled_dir(out: str | os.PathLike) -> Iterator[Path]:
    """Build a directory under a hidden sibling of ``out`` (the block writes into the path it
    is given) and rename it to ``out`` when the block ends; on an error the sibling is removed.
    The rename fails with ``OSError`` if a non-empty ``out`` appeared meanwhile."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.tmp"))
    try:
        yield tmp
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def read_checked_manifest(
    meta_file: Path,
    version: int,
    error: type[Exception],
    what: str,
    files: tuple[str, ...] | None = None,
) -> dict[str, Any]:
    """Read a JSON manifest with a ``format_version`` and a ``sha256`` map (relative path ->
    digest), and check every listed file (``files``, or all of the map) against it.

    Raises ``error`` naming the file that is missing, corrupt, truncated or altered.
    """
    try:
        meta = json.loads(meta_file.read_text())
    except FileNotFoundError:
        raise error(f"{meta_file}: missing (not a {what}?)") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise error(f"{meta_file}: corrupt ({e})") from None
    if not isinstance(meta, dict) or meta.get("format_version") != version:
        raise error(f"{meta_file}: unsupported {what} format")
    sums = meta.get("sha256", {})
    for rel in sorted(sums) if files is None else files:
        fp = meta_file.parent / rel
        if not fp.is_file():
            raise error(f"{fp}: missing")
        if sha256_file(fp) != sums.get(rel):
            raise error(f"{fp}: checksum mismatch (truncated or altered)")
    return meta


__all__ = [
    "assembled_dir",
    "atomic_write",
    "read_checked_manifest",
    "sha256_file",
    "umask_mode",
    "write_json",
]
