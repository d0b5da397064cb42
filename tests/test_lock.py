"""requirements.lock: exact pins inside pyproject's ranges, and the ones make installs."""

import re
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements.lock"


def _pins() -> dict[str, Version]:
    pins = {}
    for line in LOCK.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        req = Requirement(line)
        (spec,) = req.specifier  # exactly one specifier ...
        assert spec.operator == "==", line  # ... and it is an exact pin
        name = canonicalize_name(req.name)
        assert name not in pins, f"{name} pinned twice"
        pins[name] = Version(spec.version)
    return pins


def _project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def test_the_lock_pins_every_dependency_inside_its_range():
    pins = _pins()
    project = _project()
    wanted = [Requirement(r) for r in project["dependencies"]]
    wanted += [Requirement(r) for r in project["optional-dependencies"]["test"]]
    for req in wanted:
        name = canonicalize_name(req.name)
        assert name in pins, f"{name} is not in requirements.lock"
        assert req.specifier.contains(pins[name], prereleases=True), (name, pins[name])
    assert canonicalize_name(project["name"]) not in pins  # the project itself is not pinned
    # The versions the shipped results were made with (a newer MuJoCo builds other piles).
    assert pins["mujoco"] == Version("4.0.1") and pins["dm-control"] == Version("1.0.52")
    # No local label: "==2.13.0" accepts the CPU wheel (2.13.0+cpu) make installs first.
    assert pins["torch"] == Version("2.13.0") and not pins["torch"].local


def test_make_installs_with_the_lock_and_rebuilds_when_it_changes():
    text = (ROOT / "Makefile").read_text()
    target = re.search(r"^\$\(VENV\)/\.installed:(.*)$", text, re.M)
    assert target is not None and "requirements.lock" in target.group(1).split()
    assert "-c requirements.lock -e '.[test]'" in text
    assert "-c requirements.lock torch==2.13.0" in text
