"""Scripted recoveries on the evaluation episodes: the levers a learned recovery can pull.

Runs the nominal plan on the episodes that ``rc-bullet evaluate`` uses (same task, episodes and
seed), and from every detected failure tries fixed scripted recoveries: each nominal option
alone, and short primitive sequences followed by an option (the paper's learned recoveries:
on the shelf "up, then Place" and Place started from deeper inside the shelf; in pick-place a
quarter turn about the vertical before reaching in). Prints one JSON object (per policy the
failures recovered, by failure type), or with ``--markdown`` a table.

``--pp DATASET`` fits PP's precondition models on a failure dataset's nominal trajectories,
as ``rc-bullet train --method pp`` does, and adds, after each sequence, the option they rate
best (PP's finisher) with how often it chose each option: whether PP's end could recover
after the primitives that RC's recovery takes.

    python tools/recovery_floor.py --task shelf --episodes 200 --seed 1 --markdown
    python tools/recovery_floor.py --task shelf --episodes 80 --seed 1 --pp runs/v2/failures/shelf
    python tools/recovery_floor.py --task cluttered-shelf --config push.yaml --by-contact
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from collections.abc import Callable

import numpy as np

from rc_bullet.config import PPConfig, TaskConfig
from rc_bullet.discovery import FailureDataset
from rc_bullet.envs import GRIPPER_NAMES, RecoveryMDP, StateValue, run_recovery
from rc_bullet.episodes import evaluation_episodes
from rc_bullet.evaluate import with_target_object
from rc_bullet.preconditions import Preconditions
from rc_bullet.schema import load_yaml
from rc_bullet.skills import PRIMITIVE_NAMES
from rc_bullet.tasks import TASK_CLASSES, ShelfTask, Task, make_task
from rc_bullet.types import FailureEvent

OPEN = len(PRIMITIVE_NAMES) + GRIPPER_NAMES.index("open")

# primitive sequences (names, END-EFFECTOR frame), each then handed to an option. Shelf side
# grasp: TCP +x is world up, TCP +z is into the shelf. Pick-place: TCP z points down, so yaw
# is a turn about the vertical.
SEQUENCES: dict[str, list[tuple[tuple[str, ...], str]]] = {
    "shelf": [
        (("+x",), "Place"),
        (("+x", "+x"), "Place"),
        (("+x", "+x", "+x"), "Place"),
        (("-z", "+x", "+x"), "Place"),
        (("+z",), "Place"),
        (("+z", "+z"), "Place"),
        (("+x", "+z"), "Place"),
        (("+x",), "Pick"),
    ],
    "pick-place": [
        (("+yaw",), "GoToGrasp"),
        (("-yaw",), "GoToGrasp"),
        (("-z",), "GoToGrasp"),
        (("-z", "+yaw"), "Pick"),
    ],
}
# cluttered shelf: also sideways (TCP y is across the shelf) after backing off, to pass a
# clutter box that stands in the path
SEQUENCES["cluttered-shelf"] = (
    SEQUENCES["shelf"]
    + [(("-z", "-z", side, side), "Place") for side in ("+y", "-y")]
    + [(("-z", "-z", side, side, "+x"), "Place") for side in ("+y", "-y")]
    # back off farther than Place pushes past the jam: Place then releases short of it
    + [(("-z",) * n, "Place") for n in (1, 2, 3, 4, 7, 8)]
)
# stack: the hand works top-down (TCP z down), so -z is up
SEQUENCES["stack"] = [
    (("-z",), "Place"),
    (("-z", "-z"), "Place"),
    (("-z", "-z", "-z"), "Place"),
    (("-z", "-z"), "Move"),
]

Policy = tuple[str, Callable[[], Callable[[np.ndarray], int]]]  # MDP mode, actor factory


def _sequence(actions: list[int]) -> Callable[[], Callable[[np.ndarray], int]]:
    def make() -> Callable[[np.ndarray], int]:
        it = iter(actions)
        return lambda _obs: next(it)

    return make


def _then_best(
    actions: list[int], pre: StateValue, chosen: Counter[str], names: tuple[str, ...]
) -> Callable[[], Callable[[np.ndarray], int]]:
    """The primitives, then the option ``pre`` rates best there (counted in ``chosen``);
    ``pre`` is called with the observation, so it reads the privileged state itself."""

    def make() -> Callable[[np.ndarray], int]:
        it = iter(actions)

        def act(obs: np.ndarray) -> int:
            a = next(it, None)
            if a is not None:
                return a
            k = int(np.argmax(pre.predict(obs)))
            chosen[names[k]] += 1
            return len(PRIMITIVE_NAMES) + k

        return act

    return make


class _OnTask:
    """PP's preconditions on the task's privileged state, whatever observation is passed."""

    def __init__(self, pre: StateValue, task: Task) -> None:
        self.pre, self.task = pre, task

    def predict(self, obs: np.ndarray) -> np.ndarray:
        return self.pre.predict(self.task.privileged_state())


def scripted(
    task_name: str, pre: StateValue | None = None, chosen: dict[str, Counter[str]] | None = None
) -> dict[str, Policy]:
    """name -> (MDP mode, factory of a fresh observation -> action function). With ``pre``
    (PP's preconditions) each sequence also ends in the option ``pre`` rates best; the options
    so chosen are counted in ``chosen[name]``."""
    skills = TASK_CLASSES[task_name].skill_names
    option = {s: len(PRIMITIVE_NAMES) + i for i, s in enumerate(skills)}
    out: dict[str, Policy] = {f"option {s}": ("rc", _sequence([option[s]])) for s in skills}
    best: list[tuple[str, list[int]]] = [("", [])]
    for prims, skill in SEQUENCES.get(task_name, []):
        acts = [PRIMITIVE_NAMES.index(p) for p in prims]
        out[f"{', '.join(prims)}, then {skill}"] = ("rc", _sequence([*acts, option[skill]]))
        if all(name != ", ".join(prims) for name, _ in best):
            best.append((", ".join(prims), acts))
    if pre is not None and chosen is not None:
        for prims_name, acts in best:
            name = f"{prims_name}, then PP's pick" if prims_name else "PP's pick"
            chosen[name] = Counter()
            out[name] = ("rc", _then_best(acts, pre, chosen[name], skills))
    retreat = PRIMITIVE_NAMES.index("-z")  # back along the TCP's approach axis
    out["open, then -z (RLR actions)"] = ("rlr", _sequence([OPEN] + [retreat] * 100))
    return out


# where a shelf failure came along the push (m still to go to the place target, first match)
PUSH_BINS = ((0.08, ">= 8 cm to go"), (0.02, "2-8 cm to go"), (-np.inf, "< 2 cm to go"))


def kind_of(
    failure: FailureEvent, clutter: tuple[str, ...] = (), to_go: float | None = None
) -> str:
    """The failure's type, with ``, clutter`` when it touched one of the ``clutter`` bodies,
    and with where along Place's push it came when ``to_go`` (m) is given: how far the target's
    centre still was from the place target along the approach."""
    kind = failure.type
    if any(body in clutter for body in failure.contacts):
        kind += ", clutter"
    if to_go is not None:
        kind += ", " + next(label for edge, label in PUSH_BINS if to_go >= edge)
    return kind


def push_to_go(task: Task) -> float:
    """Shelf tasks: how far (m, along the approach, world +x) the target's centre is short of
    the place target (negative: past it)."""
    if not isinstance(task, ShelfTask):
        raise ValueError(f"--by-push needs a shelf task, not {task.name!r}")
    return float(task.place_target()[0] - task.target_pose().position[0])


def floor(
    task_name: str,
    episodes: int,
    seed: int,
    by_contact: bool = False,
    target_object: str | None = None,
    cfg: TaskConfig | None = None,
    pp_dataset: str | None = None,
    by_push: bool = False,
) -> dict:
    """Run every scripted recovery from every failure of the evaluation episodes.

    ``by_contact`` splits each failure type by whether the robot or its load touched a clutter
    object when the detector fired (``collision, clutter``). ``target_object`` swaps the shelf
    tasks' box for another object, as ``rc-bullet evaluate --object`` does. ``cfg`` is the
    task config (``rc-bullet evaluate --config``), the default without it. ``pp_dataset``: a
    failure dataset of the task whose trajectories PP's preconditions are fitted on (the
    default :class:`PPConfig`, seed 0), to add their pick after each sequence. ``by_push``
    (shelf tasks) splits each failure type by how far the target still was from the place
    target along the approach (:data:`PUSH_BINS`): a floor-edge strike early in the push,
    or a failure near its end, where a fresh 15 cm Place overshoots.
    """
    pre, chosen = None, {}
    if pp_dataset is not None:
        ds = FailureDataset(pp_dataset)
        if ds.task_name != task_name:
            raise ValueError(f"{pp_dataset} is a {ds.task_name!r} dataset, not {task_name!r}")
        n_skills = len(TASK_CLASSES[task_name].skill_names)
        pre, _ = Preconditions.fit(ds.trajectories(), n_skills, PPConfig())
    failures: Counter[str] = Counter()
    nominal = 0
    cfg = cfg or TaskConfig()
    if target_object is not None:
        cfg = with_target_object(task_name, cfg, target_object)
    with make_task(task_name, cfg) as task:
        on_task = None if pre is None else _OnTask(pre, task)
        policies = scripted(task_name, on_task, chosen)
        recovered = {name: Counter() for name in policies}
        for ep in evaluation_episodes(task, episodes, seed):
            if ep.outcome == "success":
                nominal += 1
            if ep.state is None:
                continue
            assert task.failure is not None  # the task stands at the live failure
            kind = kind_of(
                task.failure,
                task.detector.clutter if by_contact else (),
                push_to_go(task) if by_push else None,
            )
            failures[kind] += 1
            snap = ep.state()
            for name, (mode, make_act) in policies.items():
                ep.begin_recovery(task, snap)
                ok = run_recovery(RecoveryMDP(task, None, mode), make_act()).success
                recovered[name][kind] += int(ok)
    return {
        "task": task_name,
        "episodes": episodes,
        "seed": seed,
        **({"object": target_object} if target_object is not None else {}),
        "nominal_success": nominal / episodes,
        "failures": dict(sorted(failures.items())),
        "recovered": {
            n: {"total": sum(c.values()), **dict(sorted(c.items()))} for n, c in recovered.items()
        },
        **({"pp_chose": {n: dict(sorted(c.items())) for n, c in chosen.items()}} if chosen else {}),
    }


def markdown(res: dict) -> str:
    kinds = list(res["failures"])
    total = sum(res["failures"].values())
    head = " | ".join(f"{k} ({res['failures'][k]})" for k in kinds)
    lines = [
        f"| scripted recovery | recovered of {total} | {head} |",
        "|---|---|" + "---|" * len(kinds),
    ]
    for name, c in res["recovered"].items():
        cells = " | ".join(str(c.get(k, 0)) for k in kinds)
        pick = res.get("pp_chose", {}).get(name)
        if pick is not None:
            name += " (" + ", ".join(f"{k} {v}" for k, v in pick.items()) + ")"
        lines.append(f"| {name} | {c['total']} | {cells} |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="shelf", choices=list(TASK_CLASSES))
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--markdown", action="store_true", help="print a table, not JSON")
    p.add_argument("--by-contact", action="store_true", help="split failures that touched clutter")
    p.add_argument("--object", default=None, help="shelf tasks: box, can, bottle or mustard")
    p.add_argument("--config", default=None, help="YAML file of TaskConfig keys")
    p.add_argument("--pp", default=None, metavar="DATASET", help="add PP's pick (a dataset)")
    p.add_argument(
        "--by-push", action="store_true", help="shelf tasks: split failures by where in the push"
    )
    args = p.parse_args()
    cfg = load_yaml(TaskConfig, args.config) if args.config else None
    res = floor(
        args.task,
        args.episodes,
        args.seed,
        args.by_contact,
        args.object,
        cfg,
        args.pp,
        args.by_push,
    )
    print(markdown(res) if args.markdown else json.dumps(res))


if __name__ == "__main__":
    main()
