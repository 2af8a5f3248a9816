"""Another arm, end to end: the Franka Panda that ships with PyBullet (``pybullet_data``).

Writes the Panda's ``robot:`` description (a YAML task config for ``rc-bullet discover``,
``nominal`` and ``evaluate``) and runs a task's nominal plan with it. The description names
``panda_grasptarget`` as the TCP and the fixed flange joint ``panda_joint8`` as the F/T
joint; each task's start pose is the Assista's start TCP pose, solved for the Panda by IK
from its ready pose (a task whose pose it cannot reach is left out and starts at ``home``).

    python tools/panda.py --task pick-place --episodes 20 --seed 0 --write panda.yaml
    rc-bullet discover --task pick-place --failures 10 --seed 0 --config panda.yaml --out data/panda

Prints one JSON object: the start poses solved, and ``rc-bullet nominal``'s summary.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
import pybullet_data
import yaml

from rc_bullet.assets import RobotDescription
from rc_bullet.config import TaskConfig
from rc_bullet.episodes import run_nominal
from rc_bullet.registration import task_names
from rc_bullet.robot import ArmModel
from rc_bullet.schema import to_dict
from rc_bullet.tasks import TASK_CLASSES, make_task

READY = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)  # rad: Franka's ready pose, hand down


def panda() -> RobotDescription:
    """The Panda of ``pybullet_data``, with a start pose for every task IK can reach."""
    desc = RobotDescription(
        urdf=Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf",
        arm_joints=tuple(f"panda_joint{i}" for i in range(1, 8)),
        finger_joints=("panda_finger_joint1", "panda_finger_joint2"),
        tcp_frame="panda_grasptarget",
        ft_joint="panda_joint8",
        gripper_links=("panda_hand", "panda_leftfinger", "panda_rightfinger"),
        home=READY,
        gripper_open=0.04,
    )
    arm, assista = ArmModel(desc), ArmModel()
    start = {}
    for name in task_names():
        q = TASK_CLASSES[name].start_q
        if q is None:
            continue
        res = arm.ik(assista.tcp_pose(np.array(q)), np.array(READY))
        if res.success and arm.within_limits(res.q, margin=0.05):
            start[name] = tuple(round(float(v), 5) for v in res.q)
    return dataclasses.replace(desc, start_q=start)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default="pick-place", choices=task_names())
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--write", type=Path, help="write the description here, as a task config")
    args = ap.parse_args()
    desc = panda()
    if args.write:
        args.write.write_text(yaml.safe_dump({"robot": to_dict(desc)}, sort_keys=False))
    with make_task(args.task, TaskConfig(robot=desc)) as task:
        summary = run_nominal(task, args.episodes, args.seed)
    print(json.dumps({"start_q": desc.start_q, "nominal": summary}))


if __name__ == "__main__":
    main()
