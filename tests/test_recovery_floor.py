"""tools/recovery_floor.py: the scripted recoveries are the action sequences their names say."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from rc_bullet.skills import PRIMITIVE_NAMES
from rc_bullet.tasks import TASK_CLASSES, make_task
from rc_bullet.types import FailureEvent

ROOT = Path(__file__).resolve().parents[1]


def _floor_module():
    spec = importlib.util.spec_from_file_location("floor", ROOT / "tools" / "recovery_floor.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _actions(policy, n):
    mode, make = policy
    act = make()
    return mode, [act(np.zeros(1)) for _ in range(n)]


def test_a_named_sequence_is_its_primitives_then_its_option():
    policies = _floor_module().scripted("cluttered-shelf")
    place = len(PRIMITIVE_NAMES) + TASK_CLASSES["cluttered-shelf"].skill_names.index("Place")
    back, side = PRIMITIVE_NAMES.index("-z"), PRIMITIVE_NAMES.index("+y")
    mode, acts = _actions(policies["-z, -z, -z, -z, -z, -z, -z, then Place"], 8)
    assert (mode, acts) == ("rc", [back] * 7 + [place])
    assert _actions(policies["-z, -z, +y, +y, then Place"], 5)[1] == [back] * 2 + [side] * 2 + [
        place
    ]
    # a fresh actor starts the sequence again
    assert _actions(policies["option Place"], 1)[1] == [place]
    assert _actions(policies["option Place"], 1)[1] == [place]


def test_failures_that_touch_clutter_are_told_apart_only_when_asked():
    kind_of = _floor_module().kind_of
    hit = FailureEvent("collision", "Place", 90, "31 N", ("box", "clutter1"))
    edge = FailureEvent("collision-slip", "Place", 90, "40 N", ("box", "shelf"))
    clutter = ("clutter0", "clutter1")  # the task's detector names them
    assert kind_of(hit, clutter) == "collision, clutter"
    assert kind_of(edge, clutter) == "collision-slip"
    assert kind_of(hit) == "collision"


class _Rates:
    """A StateValue that rates the last option best."""

    def predict(self, obs):
        return np.array([0.1, 0.2, 0.7])


def test_pps_pick_follows_the_primitives_and_is_counted():
    mod = _floor_module()
    chosen = {}
    policies = mod.scripted("shelf", _Rates(), chosen)
    up, place = PRIMITIVE_NAMES.index("+x"), len(PRIMITIVE_NAMES) + 2
    assert _actions(policies["+x, +x, then PP's pick"], 3) == ("rc", [up, up, place])
    assert _actions(policies["PP's pick"], 1) == ("rc", [place])
    assert chosen["+x, +x, then PP's pick"] == {"Place": 1}
    assert "+x, then PP's pick" in policies and "+x, +x, then Place" in policies
    assert mod.scripted("shelf").keys() < policies.keys()  # only asked for, it is added


def test_shelf_failures_are_split_by_where_the_push_came_only_when_asked():
    kind_of = _floor_module().kind_of
    edge = FailureEvent("collision", "Place", 90, "31 N", ("box", "shelf"))
    assert kind_of(edge, (), 0.12) == "collision, >= 8 cm to go"
    assert kind_of(edge, (), 0.05) == "collision, 2-8 cm to go"
    assert kind_of(edge, (), -0.01) == "collision, < 2 cm to go"
    assert kind_of(edge, ("shelf",), 0.0) == "collision, clutter, < 2 cm to go"
    assert kind_of(edge) == "collision"


def test_the_push_split_is_refused_off_the_shelf():
    with make_task("pick-place") as task, pytest.raises(ValueError, match="shelf task"):
        _floor_module().push_to_go(task)
