"""tools/setup_check.py: a missing library stops `make` with one message, or is installed as root.

The system tools it calls (dpkg-query, ldconfig, apt-get) are replaced by stub scripts put first
on PATH, so every case runs on any machine in well under a second.
"""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "tools" / "setup_check.py"

# dpkg-query -W -f=${Status} PACKAGE: every package installed except libegl-mesa0, which appears
# once the file $INSTALLED_MARKER exists (the apt-get stub creates it).
DPKG_QUERY = """#!/bin/sh
for package; do :; done
if [ "$package" = libegl-mesa0 ] && [ ! -e "$INSTALLED_MARKER" ]; then
    echo "dpkg-query: no packages found matching $package" >&2
    exit 1
fi
printf 'install ok installed'
"""
APT_GET = """#!/bin/sh
echo "$@" >> "$APT_LOG"
case "$1" in install) : > "$INSTALLED_MARKER";; esac
exit "${APT_STATUS:-0}"
"""
# ldconfig -p on a machine with every library but Mesa's EGL driver.
LDCONFIG = """#!/bin/sh
printf '\\tlibEGL.so.1 (libc6,x86-64) => /lib/libEGL.so.1\\n'
printf '\\tlibOpenGL.so.0 (libc6,x86-64) => /lib/libOpenGL.so.0\\n'
"""


def _stub(directory: Path, name: str, text: str) -> None:
    path = directory / name
    path.write_text(text)
    path.chmod(0o755)


def _run(tmp_path: Path, *args: str, path: str, **env: str) -> subprocess.CompletedProcess:
    full_env = dict(os.environ, MUJOCO_GL="egl")
    full_env.update(
        PATH=path,
        APT_LOG=str(tmp_path / "apt.log"),
        INSTALLED_MARKER=str(tmp_path / "installed"),
        **env,
    )
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args], env=full_env, capture_output=True, text=True
    )


@pytest.fixture
def stubs(tmp_path: Path) -> Path:
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    _stub(bin_dir, "dpkg-query", DPKG_QUERY)
    _stub(bin_dir, "apt-get", APT_GET)
    return bin_dir


def test_missing_package_gives_the_command_to_run_not_a_traceback(tmp_path, stubs):
    result = _run(tmp_path, "--no-install", path=f"{stubs}{os.pathsep}{os.environ['PATH']}")
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    assert "missing libegl-mesa0 (Mesa's EGL driver)" in result.stderr
    assert "Run:  sudo apt-get install libegl-mesa0\n" in result.stderr
    assert not (tmp_path / "apt.log").exists()  # --no-install never calls apt-get


def test_rendering_is_not_checked_when_mujoco_renders_otherwise(tmp_path, stubs):
    path = f"{stubs}{os.pathsep}{os.environ['PATH']}"
    result = _run(tmp_path, "--no-install", path=path, MUJOCO_GL="osmesa")
    assert (result.returncode, result.stderr) == (0, "")


@pytest.mark.skipif(os.geteuid() != 0, reason="the install path runs only as root")
def test_as_root_apt_get_installs_what_is_missing(tmp_path, stubs):
    result = _run(tmp_path, path=f"{stubs}{os.pathsep}{os.environ['PATH']}")
    assert result.returncode == 0, result.stderr
    calls = (tmp_path / "apt.log").read_text().splitlines()
    assert calls == ["update -qq", "install -y -qq --no-install-recommends libegl-mesa0"]


@pytest.mark.skipif(os.geteuid() != 0, reason="the install path runs only as root")
def test_as_root_a_failing_apt_get_is_reported_with_the_command(tmp_path, stubs):
    result = _run(tmp_path, path=f"{stubs}{os.pathsep}{os.environ['PATH']}", APT_STATUS="100")
    assert result.returncode == 1
    assert "`apt-get update -qq` failed with exit status 100" in result.stderr
    assert "sudo apt-get install libegl-mesa0" in result.stderr
    assert "Traceback" not in result.stderr


def test_without_dpkg_libraries_are_looked_up_with_ldconfig(tmp_path):
    # PATH holds only the ldconfig stub: no dpkg-query, no apt-get (a non-Debian machine).
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    _stub(bin_dir, "ldconfig", LDCONFIG)
    result = _run(tmp_path, path=str(bin_dir))
    assert result.returncode == 1
    assert "missing libegl-mesa0 (Mesa's EGL driver)" in result.stderr
    assert "libegl1" not in result.stderr and "libopengl0" not in result.stderr
    assert "package manager" in result.stderr and "sudo apt-get" not in result.stderr


def test_old_python_is_named_with_the_version_needed():
    spec = importlib.util.spec_from_file_location("setup_check", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.check_python((3, 11, 0)) is None
    message = module.check_python((3, 9, 2))
    assert "needs Python >= 3.11" in message and "is Python 3.9.2" in message
