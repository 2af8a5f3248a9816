"""World snapshots: the records, and their directory format on disk.

A :class:`Snapshot` lives in memory (a PyBullet state id plus the Python-side state); a
:class:`DiskSnapshot` is read back from a directory holding ``scene.json``, ``state.bullet``
(PyBullet's own format), ``python_state.json`` and ``snapshot.json`` (format, world key and a
SHA-256 of the others). No pickle. Taking and restoring them is :class:`rc_bullet.sim.World`'s
work; this module only knows the records and the files, and imports no simulator.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from rc_bullet.assets import RobotDescription
from rc_bullet.config import SimConfig
from rc_bullet.files import (
    assembled_dir,
    atomic_write,
    check_files,
    fsync_files,
    read_json,
    read_manifest,
    sha256_file,
)
from rc_bullet.scene import SceneError, SceneSpec
from rc_bullet.schema import to_dict

SNAPSHOT_FORMAT = 1
_SNAPSHOT_FILES = ("scene.json", "state.bullet", "python_state.json")
SNAPSHOT_FILES = (*_SNAPSHOT_FILES, "snapshot.json")  # a snapshot directory's files


class SnapshotError(ValueError):
    """A snapshot does not belong to this world, or its files are missing or corrupt."""


class Stateful(Protocol):
    """A component whose Python-side state must travel with physics snapshots."""

    def get_state(self) -> dict[str, Any]: ...

    def set_state(self, state: dict[str, Any]) -> None: ...


@dataclass
class Snapshot:
    """An in-memory snapshot of a :class:`World`; its PyBullet state is freed when dropped."""

    key: str
    scene_name: str
    state_id: int
    python_state: dict[str, Any]


@dataclass(frozen=True)
class DiskSnapshot:
    """A snapshot read back from disk by :func:`load_snapshot` (checksums verified)."""

    key: str
    scene: SceneSpec
    bullet_file: Path
    python_state: dict[str, Any]


def scene_key(scene: SceneSpec, robot: RobotDescription, cfg: SimConfig) -> str:
    """Identity of a world's structure: snapshots restore only into a world with the same key."""
    h = hashlib.sha256()
    h.update(scene.to_json().encode())
    h.update(Path(robot.urdf).read_bytes())
    h.update(json.dumps(to_dict(cfg), sort_keys=True).encode())
    return h.hexdigest()[:16]


def write_snapshot(
    out: Path,
    key: str,
    scene: SceneSpec,
    python_state: dict[str, Any],
    save_bullet: Callable[[Path], None],
) -> None:
    """Write a snapshot directory at ``out`` atomically; ``save_bullet`` writes the physics
    state to the path it is given."""
    with assembled_dir(out) as tmp:
        (tmp / "scene.json").write_text(scene.to_json())
        save_bullet(tmp / "state.bullet")
        (tmp / "python_state.json").write_text(json.dumps(python_state, sort_keys=True, indent=1))
        meta = {
            "format_version": SNAPSHOT_FORMAT,
            "key": key,
            "scene": scene.name,
            "sha256": {f: sha256_file(tmp / f) for f in _SNAPSHOT_FILES},
        }
        (tmp / "snapshot.json").write_text(json.dumps(meta, sort_keys=True, indent=1))
        fsync_files(tmp / f for f in SNAPSHOT_FILES)


def load_snapshot(path: str | Path) -> DiskSnapshot:
    """Read and verify a snapshot directory written by :meth:`World.save_to_disk`.

    Raises :class:`SnapshotError` naming the file that is missing, truncated or altered.
    """
    path = Path(path)
    meta_file = path / "snapshot.json"
    meta = read_manifest(meta_file, SNAPSHOT_FORMAT, SnapshotError, "snapshot directory")
    check_files(meta_file, meta.get("sha256"), _SNAPSHOT_FILES, SnapshotError, "snapshot")
    try:
        scene = SceneSpec.from_json((path / "scene.json").read_text())
    except SceneError as e:
        raise SnapshotError(f"{path / 'scene.json'}: {e}") from None
    python_state = read_json(path / "python_state.json", SnapshotError)
    if not isinstance(python_state, dict):
        raise SnapshotError(f"{path / 'python_state.json'}: not a JSON object")
    return DiskSnapshot(str(meta["key"]), scene, path / "state.bullet", python_state)


_CHILD = """
import json, sys
from pathlib import Path
import numpy as np
from rc_bullet.config import TaskConfig
from rc_bullet.schema import from_dict
from rc_bullet.sim import physics_state
from rc_bullet.snapshot import load_snapshot, max_state_difference
from rc_bullet.tasks import make_task
job = json.loads(sys.stdin.read())
task = make_task(job["task"], from_dict(TaskConfig, job["task_config"]))
for i, path in enumerate(job["snapshots"]):
    print("rc_bullet-check:", i, flush=True)
    task.restore(load_snapshot(path))
    if job["reference"]:
        ref = Path(path) / job["reference"]
        try:
            with np.load(ref, allow_pickle=False) as z:
                saved = {k: z[k] for k in z.files}
            err = max_state_difference(saved, physics_state(task.world))
        except (OSError, ValueError) as e:
            print("rc_bullet-check-error:", f"{ref}: not this record's state ({e})", flush=True)
            sys.exit(3)
        if not err <= 1e-6:
            print("rc_bullet-check-error:", f"{Path(path) / 'state.bullet'}: restores to"
                  f" another state than its {ref.name} ({err:g})", flush=True)
            sys.exit(3)
print("rc_bullet-check: ok", flush=True)
"""
# a check that passed is remembered under a name with this version: a stronger check since
# (2: the restored state compared with the saved one) is not skipped by an older pass
CHECK_VERSION = 2


def check_restores(
    task: str,
    task_config: dict[str, Any],
    snapshots: Sequence[Path],
    marker: Path,
    error: Callable[[str], Exception],
    reference: str | None = None,
) -> None:
    """Restore every snapshot once in a child process before this process parses any of them:
    PyBullet reads ``.bullet`` files in C, and a crafted one (re-signed, so its checksum holds)
    can crash the process that parses it. A crash or an error in the child raises
    ``error(message)`` naming the snapshot's ``state.bullet``. A crafted state may also
    corrupt memory without crashing every time; with ``reference`` (an NPZ of
    :func:`rc_bullet.sim.physics_state` in each snapshot directory) the restored state must
    match it to 1e-6, so such a state is refused even when the child survives it. Passing
    writes ``marker``, and a ``marker`` that exists skips the check: name it by a digest that
    covers every state file's bytes, and by :data:`CHECK_VERSION`."""
    if marker.exists():
        return
    job = {
        "task": task,
        "task_config": task_config,
        "snapshots": [str(p) for p in snapshots],
        "reference": reference,
    }
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD],
        input=json.dumps(job),
        capture_output=True,
        text=True,
    )
    said = [x.split()[-1] for x in proc.stdout.splitlines() if x.startswith("rc_bullet-check:")]
    for line in proc.stdout.splitlines():
        if line.startswith("rc_bullet-check-error: "):
            raise error(line.removeprefix("rc_bullet-check-error: ") + "; not used")
    if proc.returncode != 0 or said[-1:] != ["ok"]:
        if proc.returncode < 0:
            how = f"crashed the check process (signal {-proc.returncode})"
        else:
            how = "failed: " + ((proc.stderr.strip().splitlines() or ["no output"])[-1])
        if said and said[-1] != "ok":
            where = str(Path(snapshots[int(said[-1])]) / "state.bullet")
        else:
            where = f"{task}'s task (before any snapshot)"
        raise error(f"{where}: restoring it {how}; not used")
    try:
        atomic_write(marker, b"checked\n")
    except OSError:
        pass  # an unwritable cache: checked again next time


def max_state_difference(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> float:
    """Largest absolute difference between two :func:`physics_state` records (0.0 = equal)."""
    if a.keys() != b.keys():
        raise ValueError("states of different worlds")
    return max((float(np.max(np.abs(a[k] - b[k]))) if a[k].size else 0.0) for k in a)


__all__ = [
    "CHECK_VERSION",
    "SNAPSHOT_FILES",
    "SNAPSHOT_FORMAT",
    "DiskSnapshot",
    "Snapshot",
    "SnapshotError",
    "Stateful",
    "check_restores",
    "load_snapshot",
    "max_state_difference",
    "scene_key",
    "write_snapshot",
]
