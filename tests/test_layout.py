"""The code's layout as docs/architecture.md describes it, and the one-module rule for heavy
imports."""

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "rc_bullet"
MAX_LINES = 600


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if p.name != "__init__.py")


def _module_map() -> str:
    text = (ROOT / "docs" / "architecture.md").read_text()
    start = text.index("## Module map")
    return text[start:]


def test_the_module_map_names_every_module_and_only_existing_ones():
    table = _module_map()
    named = set(re.findall(r"`(rc_bullet/[\w/]+(?:\.py)?/?)`", table))
    missing = [
        str(p.relative_to(ROOT))
        for p in _modules()
        if str(p.relative_to(ROOT)) not in named
        and not any(n.endswith("/") and str(p.relative_to(ROOT)).startswith(n) for n in named)
    ]
    assert not missing, f"the module map lacks {missing}"
    absent = [n for n in named if not (ROOT / n).exists()]
    assert not absent, f"the module map names files that do not exist: {absent}"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_module_size(path):
    n = len(path.read_text().splitlines())
    assert n <= MAX_LINES, f"{path.name} has {n} lines; split it (one concept per module)"


HEAVY = {
    "pybullet": {"sim.py"},
    "pinocchio": {"robot.py"},
    "lightgbm": {"gbm.py"},
    "stable_baselines3": {"train.py", "policy.py", "legacy.py"},
}


def test_each_heavy_dependency_is_imported_in_its_own_modules():
    found: dict[str, set[str]] = {k: set() for k in HEAVY}
    for path in _modules():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top in found:
                    found[top].add(path.name)
    assert found == HEAVY
