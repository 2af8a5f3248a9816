"""Which observation fields a policy's first recovery action hangs on: a transfer diagnosis.

Runs the nominal plan on the episodes that ``rc-bullet evaluate`` uses (same task, episodes and
seed), once with the trained object (``--reference``) and once with the object swapped
(``--object``, as ``rc-bullet evaluate --object`` does), and at every detected failure asks
the policy for its first action (deterministic, as evaluation does). Then, for each
``--field``, it sets that observation field to its median over the reference object's
failures and asks again. A first action that changes when a field takes the trained object's
value shows which cue sends the policy elsewhere on the new object; no simulation follows the
action, so this says where the policy goes, not whether it recovers.

    python tools/obs_cues.py --task shelf --policy runs/v4/shelf/rc/seed0 --object can \\
        --field opening_over_hold --field target_from_place --markdown

(The field names are the policy's observation's: the shelf's version 4 reads in the nominal
model's frame; version 3's were ``gripper_opening`` and ``target_position_observed``.)

Prints one JSON object (per object and variant, ``{failure type: {action: count}}``), or with
``--markdown`` a table.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter

import numpy as np

from rc_bullet.envs import RecoveryMDP
from rc_bullet.evaluate import Policy, eval_rng, load_policy, task_config_of, with_target_object
from rc_bullet.prefixes import simulate_prefixes
from rc_bullet.tasks import make_task


def field_slices(fields: tuple[tuple[str, int, str], ...]) -> dict[str, slice]:
    """Each observation field's slice of the observation vector."""
    out, at = {}, 0
    for name, size, _ in fields:
        out[name] = slice(at, at + size)
        at += size
    return out


def failure_observations(
    policy: Policy, episodes: int, seed: int, target_object: str | None
) -> tuple[list[tuple[str, np.ndarray]], tuple[str, ...], dict[str, slice]]:
    """(failure type, observation at the recovery's start) of every failed episode, the
    policy's action names and the observation's field slices."""
    cfg = task_config_of(policy)
    if target_object is not None:
        cfg = with_target_object(policy.cfg.task, cfg, target_object)
    rows = []
    with make_task(policy.cfg.task, cfg) as task:
        names = RecoveryMDP(task, policy.cfg.env, policy.mode).action_names
        for _, outcome, noise_seed in simulate_prefixes(
            task, episodes, lambda i: eval_rng(seed, i)
        ):
            if noise_seed is None:  # a success, or a plan that ended with no detected failure
                continue
            task.begin_recovery(np.random.default_rng(noise_seed))
            mdp = RecoveryMDP(task, policy.cfg.env, policy.mode)
            mdp.start()
            rows.append((outcome, mdp.observation()))
        slices = field_slices(task.obs_fields)
    return rows, names, slices


def cues(
    run: str,
    target_object: str,
    fields: list[str],
    reference: str = "box",
    episodes: int = 200,
    seed: int = 1,
) -> dict:
    """First actions on ``reference``'s and ``target_object``'s failures, and on the latter's
    with each of ``fields`` (and all of them together) set to the reference's median."""
    policy = load_policy(run)

    def first_actions(rows, names, change=lambda o: o) -> dict[str, dict[str, int]]:
        table: dict[str, Counter[str]] = {}
        for kind, obs in rows:
            a = policy.act(change(obs.copy()).astype(np.float32))
            table.setdefault(kind, Counter())[names[a]] += 1
        return {k: dict(c.most_common()) for k, c in sorted(table.items())}

    ref_rows, names, slices = failure_observations(policy, episodes, seed, reference)
    unknown = [f for f in fields if f not in slices]
    if unknown:
        raise ValueError(f"unknown observation field(s) {unknown}; the fields are {list(slices)}")
    rows, _, _ = failure_observations(policy, episodes, seed, target_object)
    ref = np.array([o for _, o in ref_rows])
    medians = {f: np.median(ref[:, slices[f]], axis=0) for f in fields}

    def setting(chosen: list[str]):
        def change(o: np.ndarray) -> np.ndarray:
            for f in chosen:
                o[slices[f]] = medians[f]
            return o

        return change

    variants = {"as is": first_actions(rows, names)}
    for f in fields:
        variants[f"{f} := {reference}'s"] = first_actions(rows, names, setting([f]))
    if len(fields) > 1:
        variants[f"all of them := {reference}'s"] = first_actions(rows, names, setting(fields))
    obs = np.array([o for _, o in rows])
    return {
        "run": run,
        "episodes": episodes,
        "seed": seed,
        "reference": reference,
        "object": target_object,
        "medians": {
            f: {
                reference: np.round(medians[f], 4).tolist(),
                target_object: np.round(np.median(obs[:, slices[f]], axis=0), 4).tolist(),
            }
            for f in fields
        },
        reference: first_actions(ref_rows, names),
        target_object: variants,
    }


def markdown(res: dict) -> str:
    ref, obj = res["reference"], res["object"]
    rows = [(f"{ref} (trained)", res[ref])] + [(f"{obj}, {k}", v) for k, v in res[obj].items()]
    lines = ["| failures, observation | first action by failure type |", "|---|---|"]
    for name, table in rows:
        cells = "; ".join(
            f"{kind}: " + ", ".join(f"{a} {n}" for a, n in acts.items())
            for kind, acts in table.items()
        )
        lines.append(f"| {name} | {cells} |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policy", required=True, help="a run directory")
    p.add_argument(
        "--object", required=True, help="the object swapped in (shelf: can, bottle, mustard)"
    )
    p.add_argument("--reference", default="box", help="the object the policy was trained on")
    p.add_argument("--field", action="append", default=[], help="an observation field name")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--markdown", action="store_true", help="print a table, not JSON")
    args = p.parse_args()
    res = cues(args.policy, args.object, args.field, args.reference, args.episodes, args.seed)
    print(markdown(res) if args.markdown else json.dumps(res))


if __name__ == "__main__":
    main()
