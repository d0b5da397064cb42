"""The built wheel holds the packages with their shipped models, and works outside the repo."""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("brickpile", "envs", "agents", "sampler", "perception", "experiments")
# The models the code loads with importlib.resources (agents.utility, perception.model).
SHIPPED_MODELS = (
    "agents/grasp_success.json",
    "agents/pose_utility.json",
    "perception/pair_model.npz",
)
# The sweep configs the README runs (experiments.sweep finds them by name).
SHIPPED_CONFIGS = ("experiments/configs/regime.toml",)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """`pip wheel` of a copy of the project (so the build leaves nothing in the checkout)."""
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    for package in PACKAGES:
        shutil.copytree(
            ROOT / package, src / package, ignore=shutil.ignore_patterns("__pycache__", "*.nb?")
        )
    out = tmp_path_factory.mktemp("dist")
    command = [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation"]
    result = subprocess.run(
        [*command, "--no-index", "-w", str(out), str(src)], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    (path,) = out.glob("brickpile-*.whl")
    return path


def test_wheel_holds_every_module_and_the_shipped_models(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for model in (*SHIPPED_MODELS, *SHIPPED_CONFIGS):
        assert model in names
    # Every module of the source tree, subpackages included (a folder without __init__.py is
    # left out of the wheel by setuptools' package discovery).
    modules = {
        p.relative_to(ROOT).as_posix()
        for package in PACKAGES
        for p in (ROOT / package).rglob("*.py")
        if "__pycache__" not in p.parts
    }
    assert modules - names == set()
    assert not [n for n in names if n.startswith(("tests/", "results/", "tools/"))]


_OUTSIDE = """
import sys
from pathlib import Path
site = Path(sys.argv[1]).resolve()
import agents, envs, experiments, perception, sampler, gymnasium
for module in (agents, envs, experiments, perception, sampler):
    assert site in Path(module.__file__).resolve().parents, module.__file__
from agents.utility import load_grasp_model
from perception.model import default_model_path, load_default_model
assert site in default_model_path().resolve().parents
load_default_model(), load_grasp_model()
from experiments.sweep import load_config
for name in ("regime", "experiments/configs/regime.toml"):  # the README's path, from elsewhere
    assert len(load_config(Path(name))) >= 6
from experiments.sweep import find_config
assert site in find_config(Path("regime")).resolve().parents
print(gymnasium.spec("BrickPile-v0").entry_point)
"""


def test_installed_wheel_imports_and_loads_its_models_outside_the_repo(wheel, tmp_path):
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    env = dict(os.environ, PYTHONPATH=str(site))
    result = subprocess.run(
        [sys.executable, "-c", _OUTSIDE, str(site)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "envs.brickpile:BrickPileEnv"
