#!/usr/bin/env python3
"""Do other model families of the nominal runs rate the states a recovery reaches higher?

PP's reward and its end come from per-skill success models fitted on the nominal runs
(``rc_bullet.lazy.Preconditions``, LightGBM on the privileged state). On the shelf they rate
every failure state near 0, including those from which "up, then Place" succeeds. This tool
asks whether that is the model family's doing: it fits, on the same states and labels, a
logistic regression and a small MLP (tanh 64 x 64, the authors' value functions are MLPs),
then on the evaluation episodes' failures moves the hand up ``L`` = 0-3 times (``+x``, world
up in the side grasp), runs Place, and prints per model and ``L`` how often Place succeeded,
the mean rating of Place and of the best option, and the AUC of Place's rating against
Place's outcome over all the states.

    python tools/pp_model_families.py --dataset runs/v2pp/failures/shelf --episodes 40 --seed 1
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import numpy as np
import torch

from rc_bullet.config import LazyConfig, TaskConfig
from rc_bullet.discovery import FailureDataset
from rc_bullet.envs import RecoveryMDP, run_recovery
from rc_bullet.evaluate import eval_rng
from rc_bullet.lazy import Preconditions, precondition_samples
from rc_bullet.skills import PRIMITIVE_NAMES, run_plan
from rc_bullet.tasks import TASK_CLASSES, make_task

Model = Callable[[np.ndarray], np.ndarray]  # privileged state -> rating per skill


def fit_torch(x: np.ndarray, y: np.ndarray, hidden: int, epochs: int = 300) -> Model:
    """A logistic regression (``hidden`` 0) or a tanh MLP, on standardised inputs."""
    mu, sd = x.mean(0), x.std(0) + 1e-6
    xt = torch.tensor((x - mu) / sd, dtype=torch.float32)
    yt = torch.tensor(y, dtype=torch.float32)
    torch.manual_seed(0)
    d = x.shape[1]
    if hidden:
        layers = [torch.nn.Linear(d, hidden), torch.nn.Tanh()]
        layers += [torch.nn.Linear(hidden, hidden), torch.nn.Tanh(), torch.nn.Linear(hidden, 1)]
    else:
        layers = [torch.nn.Linear(d, 1)]
    net = torch.nn.Sequential(*layers)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3, weight_decay=1e-4)
    gen = torch.Generator().manual_seed(0)
    for _ in range(epochs):
        perm = torch.randperm(len(xt), generator=gen)
        for i in range(0, len(xt), 256):
            b = perm[i : i + 256]
            opt.zero_grad()
            logits = net(xt[b]).squeeze(-1)
            torch.nn.functional.binary_cross_entropy_with_logits(logits, yt[b]).backward()
            opt.step()

    def predict(s: np.ndarray) -> np.ndarray:
        z = torch.tensor((np.atleast_2d(s) - mu) / sd, dtype=torch.float32)
        return torch.sigmoid(net(z)).detach().numpy().ravel()

    return predict


def auc(score: list[float], label: list[bool]) -> float:
    s, lab = np.asarray(score), np.asarray(label, bool)
    if lab.all() or not lab.any():
        return float("nan")
    pos, neg = s[lab], s[~lab]
    return float(((pos[:, None] > neg[None]) + 0.5 * (pos[:, None] == neg[None])).mean())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dataset", required=True, help="a shelf failure dataset (with 'state')")
    p.add_argument("--episodes", type=int, default=40)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(1)
    ds = FailureDataset(args.dataset)
    skills = TASK_CLASSES[ds.task_name].skill_names
    if "Place" not in skills:
        raise SystemExit(
            f"{args.dataset}: a {ds.task_name!r} dataset; this tool needs a shelf task"
        )
    traj = ds.trajectories()
    lgbm, _ = Preconditions.fit(traj, len(skills), LazyConfig())
    x, skill, _, label = precondition_samples(traj)  # what Preconditions.fit learns from
    y = label.astype(float)
    models: dict[str, Model] = {"LightGBM (PP's)": lgbm.predict}
    for name, hidden in (("logistic", 0), ("MLP 64x64", 64)):
        per = [fit_torch(x[skill == k], y[skill == k], hidden) for k in range(len(skills))]
        models[name] = lambda s, per=per: np.array([f(s)[0] for f in per])
    place = len(PRIMITIVE_NAMES) + skills.index("Place")
    up = PRIMITIVE_NAMES.index("+x")
    rows: list[tuple[int, bool, dict[str, np.ndarray]]] = []
    with make_task(ds.task_name, TaskConfig()) as task:
        for i in range(args.episodes):
            rng = eval_rng(args.seed, i)
            task.reset(rng)
            if run_plan(task).failure is None:
                continue
            snap, noise = task.save(), int(rng.integers(2**63))
            for ups in range(4):
                task.restore(snap)
                task.begin_recovery(np.random.default_rng(noise))
                actions, seen = iter([up] * ups + [place]), {}

                def act(_obs: np.ndarray, actions=actions, seen=seen) -> int:
                    a = next(actions)
                    if a == place:
                        seen["state"] = task.privileged_state()
                    return a

                ok = run_recovery(RecoveryMDP(task, None, "rc"), act).success
                rows.append((ups, ok, {m: f(seen["state"]) for m, f in models.items()}))
    k = skills.index("Place")
    print("| model | up | Place succeeds | mean rating of Place | mean best rating |")
    print("|---|---|---|---|---|")
    for m in models:
        for ups in range(4):
            r = [row for row in rows if row[0] == ups]
            print(
                f"| {m} | {ups} | {sum(row[1] for row in r)} of {len(r)} | "
                f"{np.mean([row[2][m][k] for row in r]):.4f} | "
                f"{np.mean([row[2][m].max() for row in r]):.4f} |"
            )
    for m in models:
        score = auc([row[2][m][k] for row in rows], [row[1] for row in rows])
        print(f"{m}: AUC of Place's rating against Place's outcome, all states: {score:.3f}")


if __name__ == "__main__":
    main()
