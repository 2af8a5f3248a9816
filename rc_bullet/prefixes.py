"""Shared nominal prefixes: the nominal part of the evaluation episodes, simulated once.

Every run of a task is evaluated on the same fresh episodes (same seed, same count), and the
nominal plan of an episode does not depend on the policy. So the nominal part is simulated
once per (task, task version, task config, evaluation seed, episode count) and kept on disk;
each run's evaluation restores the live failure states from it and simulates only the
recovery. A cache is a directory, checked like a failure dataset::

    manifest.json        format, the key above, one outcome per episode, SHA-256 of every file
    failures/0007/       the world snapshot at the failure of episode 7 (scene.json,
                         state.bullet, python_state.json, snapshot.json)

A cache built under other settings is refused (:class:`PrefixError`), never reused. A cache
this process did not build has its snapshots restored once in a child process before they
are used here (:func:`rc_bullet.snapshot.check_restores`, remembered by the digest of its
manifest), so a crafted state file is an error naming it, not a crash. The
directory is assembled under a hidden sibling and renamed into place; when two processes build
the same cache at once, the first rename wins and the other loads it.
"""

from __future__ import annotations

import contextlib
import json
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rc_bullet.config import TaskConfig
from rc_bullet.discovery import cache_dir
from rc_bullet.episodes import eval_rng, simulate
from rc_bullet.files import (
    assembled_dir,
    atomic_write,
    check_files,
    json_digest,
    manifest_digest,
    read_manifest,
    sha256_file,
)
from rc_bullet.schema import ConfigError, from_dict, to_dict
from rc_bullet.snapshot import (
    CHECK_VERSION,
    SNAPSHOT_FILES,
    DiskSnapshot,
    SnapshotError,
    check_restores,
    load_snapshot,
)
from rc_bullet.software import versions
from rc_bullet.tasks import TASK_CLASSES, make_task

PREFIX_FORMAT = 1


class PrefixError(ValueError):
    """A nominal-prefix cache is missing, corrupt, or was built under other settings."""


@dataclass(frozen=True)
class Prefix:
    """The nominal part of one evaluation episode.

    ``outcome`` is "success", the failure type, or "no-goal". A failure also has its noise
    seed (the generator the recovery's observation noise restarts from) and its snapshot.
    """

    index: int
    outcome: str
    noise_seed: int | None = None
    snapshot: Path | None = None

    @property
    def failed(self) -> bool:
        return self.snapshot is not None

    def load(self) -> DiskSnapshot:
        if self.snapshot is None:
            raise PrefixError(f"episode {self.index} did not fail: no state to restore")
        try:
            snap = load_snapshot(self.snapshot)
        except SnapshotError as e:
            raise PrefixError(str(e)) from None
        return snap


def prefix_key(task_name: str, cfg: TaskConfig, seed: int, episodes: int) -> dict[str, Any]:
    """What a cache must match to be reused."""
    return {
        "task": task_name,
        "task_version": TASK_CLASSES[task_name].version,
        "task_config": to_dict(cfg),
        "seed": seed,
        "episodes": episodes,
    }


def prefix_dir_name(task_name: str, cfg: TaskConfig, seed: int, episodes: int) -> str:
    """A directory name that differs whenever the key does (for a cache root)."""
    key = prefix_key(task_name, cfg, seed, episodes)
    digest = json_digest(key, 10)
    version = key["task_version"]
    return f"{task_name}-v{version}-seed{seed}-n{episodes}-{digest}"


def outcomes_digest(rows: list[Any]) -> str:
    """SHA-256 of a cache's per-episode outcomes (their noise seeds and snapshot names)."""
    return json_digest(rows, 64)


def _differences(have: Any, want: Any, where: str = "", limit: int = 5) -> list[str]:
    """Where two JSON values differ, as "dotted.key: cache X, needed Y" (at most ``limit``)."""
    if isinstance(have, dict) and isinstance(want, dict):
        out: list[str] = []
        for k in sorted(set(have) | set(want)):
            sub = f"{where}.{k}" if where else str(k)
            if k not in have:
                out.append(f"{sub}: not in the cache, needed {want[k]!r}")
            elif k not in want:
                out.append(f"{sub}: in the cache ({have[k]!r}), not a setting now")
            else:
                out += _differences(have[k], want[k], sub, limit)
        return out[:limit]
    return [] if have == want else [f"{where}: cache {have!r}, needed {want!r}"]


class NominalPrefixes:
    """A nominal-prefix cache read back from disk, checked against the settings it must match,
    its snapshots restored once in a child process first (unless that passed before).

    Raises :class:`PrefixError` naming the file that is missing or altered, the setting that
    differs, or the state file that the child process could not restore.
    """

    def __init__(
        self, path: str | Path, task_name: str, cfg: TaskConfig, seed: int, episodes: int
    ) -> None:
        self.path = Path(path)
        meta_file = self.path / "manifest.json"
        meta = read_manifest(meta_file, PREFIX_FORMAT, PrefixError, "nominal-prefix cache")
        want = prefix_key(task_name, cfg, seed, episodes)
        have = {k: meta.get(k) for k in want}
        stored = have["task_config"]
        if isinstance(stored, dict):
            try:  # a key added since the cache was built has its default: the old behaviour
                have["task_config"] = to_dict(from_dict(TaskConfig, stored))
            except ConfigError:
                pass  # compared as stored: the differences name what is wrong
        diff = _differences(have, want)
        if diff:
            raise PrefixError(
                f"{self.path}: built for other settings ({'; '.join(diff)}); refusing to reuse"
                " it (delete it or give another cache directory)"
            )
        built_with = meta.get("software")  # None: a cache from before versions were recorded
        now = versions()
        # only what the cache recorded: an entry added to the record since is not a difference
        other = sorted(k for k, v in (built_with or {}).items() if now.get(k) != v)
        if other:
            # not refused: the settings match, but the bits may not (rc_bullet.software)
            warnings.warn(
                f"{self.path}: built with other software ({', '.join(other)}); its"
                " outcomes may differ from simulating the episodes with this install",
                stacklevel=2,
            )
        rows = meta.get("outcomes")
        if not isinstance(rows, list) or len(rows) != episodes:
            n = len(rows) if isinstance(rows, list) else rows
            raise PrefixError(f"{self.path}: {n} episodes recorded, {episodes} expected")
        if meta.get("outcomes_sha256") != outcomes_digest(rows):
            raise PrefixError(
                f"{meta_file}: outcomes do not match their checksum "
                "(altered, or built before 0.2.0): delete the cache to simulate it again"
            )
        for i, r in enumerate(rows):
            snap = r.get("snapshot") if isinstance(r, dict) else None
            if (
                not isinstance(r, dict)
                or not isinstance(r.get("outcome"), str)
                or (snap is not None and (snap != f"failures/{i:04d}" or "noise_seed" not in r))
            ):
                raise PrefixError(f"{meta_file}: outcomes[{i}] is malformed")
        self.prefixes = [
            Prefix(
                i,
                r["outcome"],
                r.get("noise_seed"),
                self.path / r["snapshot"] if "snapshot" in r else None,
            )
            for i, r in enumerate(rows)
        ]
        names = [f"{r['snapshot']}/{f}" for r in rows if "snapshot" in r for f in SNAPSHOT_FILES]
        check_files(meta_file, meta.get("sha256"), names, PrefixError, "cache")
        snapshots = [x.snapshot for x in self.prefixes if x.snapshot is not None]
        check_restores(task_name, to_dict(cfg), snapshots, _checked_marker(meta), PrefixError)

    def __len__(self) -> int:
        return len(self.prefixes)

    def __iter__(self) -> Iterator[Prefix]:
        return iter(self.prefixes)


def _checked_marker(meta: dict[str, Any]) -> Path:
    """Where a cache whose snapshots restored in a child process is remembered."""
    return cache_dir() / "checked" / f"prefixes-v{CHECK_VERSION}-{manifest_digest(meta)}"


def nominal_prefixes(
    path: str | Path,
    task_name: str,
    cfg: TaskConfig,
    seed: int,
    episodes: int,
    progress: Callable[[int, int], None] | None = None,
) -> NominalPrefixes:
    """The cache at ``path``, simulated first if it does not exist yet: the nominal plans of
    evaluation episodes ``0..episodes-1`` of ``seed`` (:func:`rc_bullet.episodes.eval_rng`)."""
    path = Path(path)
    if not (path / "manifest.json").exists():
        task = make_task(task_name, cfg)
        try:
            with assembled_dir(path) as tmp:
                rows = []
                for i, outcome, noise_seed in simulate(task, episodes, lambda k: eval_rng(seed, k)):
                    row: dict[str, Any] = {"outcome": outcome}
                    if noise_seed is not None:
                        rel = f"failures/{i:04d}"
                        task.world.save_to_disk(tmp / rel)
                        row.update(noise_seed=noise_seed, snapshot=rel)
                    rows.append(row)
                    if progress is not None:
                        progress(i + 1, episodes)
                files = sorted(p for p in tmp.rglob("*") if p.is_file())
                manifest = {
                    "format_version": PREFIX_FORMAT,
                    **prefix_key(task_name, cfg, seed, episodes),
                    "outcomes": rows,
                    "outcomes_sha256": outcomes_digest(rows),
                    "software": versions(),
                    "sha256": {p.relative_to(tmp).as_posix(): sha256_file(p) for p in files},
                }
                (tmp / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True))
            # this process wrote the states: a child need not restore them before it does
            with contextlib.suppress(OSError):  # an unwritable cache: checked on first use
                atomic_write(_checked_marker(manifest), b"built here\n")
        except OSError:
            if not (path / "manifest.json").exists():
                raise  # not the rename losing to another process that built the same cache
        finally:
            task.close()
    return NominalPrefixes(path, task_name, cfg, seed, episodes)


__all__ = [
    "PREFIX_FORMAT",
    "NominalPrefixes",
    "Prefix",
    "PrefixError",
    "nominal_prefixes",
    "prefix_dir_name",
    "prefix_key",
]
