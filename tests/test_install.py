"""The dependency bounds are the tested range: every dependency of pyproject.toml (the test and cluster extras
too) has a lower and an upper bound, and scripts/oldest-versions.txt, the constraints `bash scripts/test.sh
--oldest` installs, pins exactly those lower bounds, so that the oldest end of the range is what CI runs."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from packaging.version import Version

tomllib = pytest.importorskip("tomllib")  # Python 3.11+

ROOT = Path(__file__).resolve().parents[1]
_REQUIREMENT = re.compile(r"^([A-Za-z0-9_.-]+)(?:\[[^\]]*\])?(.*)$")


def _name(text: str) -> str:
    return re.sub(r"[-_.]+", "-", text).lower()


def _requirements() -> dict[str, str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    found = {}
    for line in [*project["dependencies"], *extras["test"], *extras["cluster"]]:
        name, spec = _REQUIREMENT.match(line.replace(" ", "")).groups()
        found[_name(name)] = spec
    return found


def test_every_dependency_is_bounded_both_ways():
    requirements = _requirements()
    assert len(requirements) >= 20, requirements
    loose = [n for n, spec in requirements.items() if "==" not in spec and not ("<" in spec and ">=" in spec)]
    assert not loose, f"dependencies without a lower and an upper bound: {loose}"


def test_the_oldest_constraints_pin_the_lower_bounds():
    lines = (ROOT / "scripts" / "oldest-versions.txt").read_text().splitlines()
    pinned = dict(line.split("==") for line in lines if line and not line.startswith("#"))
    pinned = {_name(n): Version(v) for n, v in pinned.items()}
    lower = {}
    for name, spec in _requirements().items():
        bound = re.search(r"(?:>=|==)([0-9][^,]*)", spec).group(1)
        if name != "torch" and name != "ruff":  # both installed at exactly one version (the README pins torch)
            lower[name] = Version(bound)
    assert pinned == lower


def test_getting_started_puts_each_dependency_where_pyproject_does():
    """hypothesis is a main dependency (alignability.strategies is public API), not the test extra's."""
    requirements = _requirements()
    main = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert any(line.startswith("hypothesis") for line in main) and "hypothesis" in requirements
    page = (ROOT / "docs" / "getting-started.md").read_text()
    test_line = next(line for line in page.splitlines() if "'.[test]'" in line)
    assert "hypothesis is a main dependency" in test_line, test_line
