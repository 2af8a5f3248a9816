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
from collections.abc import Callable, Iterable, Iterator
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


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = "") -> Iterator[Path]:
    """For writers that want a file name (a video encoder): the block writes the temporary
    sibling it is given, which is renamed to ``path`` when the block ends, removed on an error.
    ``suffix`` keeps the extension a writer may read the format from."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.tmp", suffix=suffix)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, umask_mode())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def sha256_file(path: str | os.PathLike) -> str:
    """The SHA-256 hex digest of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def json_digest(data: Any, length: int) -> str:
    """The first ``length`` hex digits of the SHA-256 of ``data`` as key-sorted JSON: a short
    name that changes whenever the data does (cache directories)."""
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:length]


def manifest_digest(meta: dict[str, Any], length: int = 16) -> str:
    """A digest of a whole manifest (every key, the SHA-256 map of its files among them) less
    its ``software`` entry: that records the install that wrote it, not what it holds."""
    return json_digest({k: v for k, v in meta.items() if k != "software"}, length)


def fsync_files(paths: Iterable[str | os.PathLike]) -> None:
    """Flush written files to the disk before the directory holding them is renamed."""
    for p in paths:
        with open(p, "rb") as fh:
            os.fsync(fh.fileno())


@contextlib.contextmanager
def assembled_dir(out: str | os.PathLike, replace: bool = False) -> Iterator[Path]:
    """Build a directory under a hidden sibling of ``out`` (the block writes into the path it
    is given) and rename it to ``out`` when the block ends; on an error the sibling is removed.
    Without ``replace`` the rename fails with ``OSError`` if a non-empty ``out`` appeared
    meanwhile; with it an existing ``out`` is swapped out first (moved aside, then deleted),
    so a reader finds the old directory or the new one, or, between two renames, none."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.tmp"))
    try:
        yield tmp
        if replace and out.exists():
            trash = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old"))
            os.replace(out, trash / "old")
            os.replace(tmp, out)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def recover_assembled(out: str | os.PathLike) -> None:
    """After a process died inside :func:`assembled_dir` for ``out``: put the old directory
    back if it died between the swap's two renames, and remove the hidden siblings it left
    (a half-built directory, a swapped-out one). Only for a caller that holds ``out``'s
    writer lock: another writer's siblings would go too."""
    out = Path(out)
    olds = sorted(out.parent.glob(f".{out.name}.old*"))
    if not out.exists():
        for trash in olds:
            if (trash / "old").is_dir():
                os.replace(trash / "old", out)
                break
    for left in [*olds, *out.parent.glob(f".{out.name}.tmp*")]:
        shutil.rmtree(left, ignore_errors=True)


def remove_torn_files(directory: str | os.PathLike) -> None:
    """Remove the temporary siblings :func:`atomic_write` leaves in ``directory`` when a
    process dies mid-write (the files they were for are intact: old or new). Only under the
    directory's writer lock."""
    for left in Path(directory).glob(".*.tmp*"):
        if left.is_file() and not left.is_symlink():
            left.unlink(missing_ok=True)


def read_json(
    path: Path, error: Callable[[str], Exception] = ValueError, missing: str = "missing"
) -> Any:
    """The JSON value in ``path``; a missing file (``missing`` says what that means) or one
    that is not UTF-8 JSON raises ``error`` naming it."""
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise error(f"{path}: {missing}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise error(f"{path}: corrupt ({e})") from None


def read_manifest(
    meta_file: Path, version: int, error: Callable[[str], Exception], what: str
) -> dict[str, Any]:
    """A JSON manifest with this ``format_version``; its files are checked by
    :func:`check_files` against the list the format names. Raises ``error`` naming the
    manifest when it is missing, corrupt or of another format."""
    meta = read_json(meta_file, error, f"missing (not a {what}?)")
    if not isinstance(meta, dict) or meta.get("format_version") != version:
        raise error(f"{meta_file}: unsupported {what} format")
    return meta


def check_files(
    meta_file: Path, sums: Any, rels: Iterable[str], error: Callable[[str], Exception], what: str
) -> None:
    """Check the files ``rels`` (relative to the manifest's directory; the list a format
    names, never the manifest's own) against its SHA-256 map ``sums``: each must be a regular
    file inside that directory reached through no link, with the recorded digest. Raises
    ``error`` naming the first that is not."""
    if not isinstance(sums, dict):
        raise error(f"{meta_file}: sha256: must map every file to its digest")
    root = meta_file.parent
    top = root.resolve()
    for rel in rels:
        fp = root / rel
        if fp.is_symlink() or not fp.resolve().is_relative_to(top):
            raise error(f"{fp}: a link or path out of the {what}")
        if not fp.is_file():
            raise error(f"{fp}: missing")
        digest = sums.get(rel)
        if not isinstance(digest, str) or sha256_file(fp) != digest:
            raise error(f"{fp}: checksum mismatch (truncated or altered)")


LOCK = ".lock"


class InUse(RuntimeError):
    """Another process is writing into this directory; the message names it."""


@contextlib.contextmanager
def locked(
    directory: str | Path, what: str = "run directory", beside: bool = False
) -> Iterator[None]:
    """Hold ``directory``'s lock while the block writes it: a second writer is refused at
    once, naming the holder. The lock is the OS's (``flock``), so a dead holder's lock is free
    again at once; the file (``DIR/.lock``, or with ``beside`` ``.NAME.lock`` next to a
    directory assembled aside and renamed, a dataset) keeps the last holder's pid and host."""
    import fcntl
    import socket

    directory = Path(directory)
    if beside:  # a directory renamed into place at the end: the lock lives next to it
        directory.parent.mkdir(parents=True, exist_ok=True)
        lock_file = directory.parent / f".{directory.name}{LOCK}"
    else:
        directory.mkdir(parents=True, exist_ok=True)
        lock_file = directory / LOCK
    while True:
        fd = os.open(lock_file, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise InUse(f"{directory}: the {what} is in use by {holder}") from None
        try:  # the file we locked is still the one at the path (not one a holder removed)
            if os.stat(lock_file).st_ino == os.fstat(fd).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
        yield
    finally:
        if beside:  # removed while held: nothing is left beside the directory
            lock_file.unlink(missing_ok=True)
        os.close(fd)  # releases the lock


__all__ = [
    "InUse",
    "assembled_dir",
    "atomic_path",
    "atomic_write",
    "check_files",
    "fsync_files",
    "json_digest",
    "locked",
    "manifest_digest",
    "read_json",
    "read_manifest",
    "recover_assembled",
    "remove_torn_files",
    "sha256_file",
    "umask_mode",
    "write_json",
]
