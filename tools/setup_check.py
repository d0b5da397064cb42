"""Check (and on Debian as root, install) what brickpile needs before `.venv` is built.

Run by the system Python that will build the venv (`make`'s venv target and `.ci/run` call it):

    python3 tools/setup_check.py [--no-install]

It needs nothing but the standard library and is written for any Python >= 3.7, so that an old
interpreter gets a message instead of a syntax error. Checked:

- Python >= 3.11 (`requires-python` in pyproject.toml);
- `venv` with `ensurepip` (Debian and Ubuntu ship it separately, as `python3.X-venv`);
- Mesa's offscreen OpenGL when `MUJOCO_GL` is `egl` (the Makefile's default): libEGL.so.1
  (libegl1), libEGL_mesa.so.0 (libegl-mesa0), the swrast DRI driver (libgl1-mesa-dri) and
  libOpenGL.so.0 (libopengl0). With dpkg, the Debian packages are checked; without it, the
  libraries are looked up with `ldconfig -p` and the DRI driver in Mesa's driver directories.

Anything missing: as root with apt-get, it is installed (`--no-install` only reports); otherwise
the script stops with one message naming the command to run, and exit status 1.
"""

import glob
import os
import shutil
import subprocess
import sys

MIN_PYTHON = (3, 11)

# Debian package -> (what it provides, the file that shows it is there without dpkg).
RENDER_PACKAGES = [
    ("libegl1", "EGL loader", "libEGL.so.1"),
    ("libegl-mesa0", "Mesa's EGL driver", "libEGL_mesa.so.0"),
    ("libgl1-mesa-dri", "Mesa's swrast (llvmpipe) DRI driver", "swrast_dri.so"),
    ("libopengl0", "OpenGL loader", "libOpenGL.so.0"),
]

# Where Mesa looks for DRI drivers when LIBGL_DRIVERS_PATH is not set (Debian multiarch,
# Fedora/Arch layouts).
DRI_DIRS = ["/usr/lib/*/dri", "/usr/lib64/dri", "/usr/lib/dri", "/usr/local/lib/dri"]


def _which(name):
    """`shutil.which` that also searches the sbin directories a non-root PATH may lack."""
    path = os.environ.get("PATH", os.defpath) + os.pathsep + "/usr/sbin:/sbin"
    return shutil.which(name, path=path)


def check_python(version=None):
    """A message when the interpreter is older than MIN_PYTHON, else None."""
    version = tuple(sys.version_info[:3] if version is None else version)
    if version[:2] >= MIN_PYTHON:
        return None
    need = ".".join(map(str, MIN_PYTHON))
    have = ".".join(map(str, version))
    return (
        f"brickpile needs Python >= {need}, but {sys.executable} is Python {have}.\n"
        f"Install Python {need} or newer and run make with it, e.g. "
        f"`make PYTHON=python{need} test`."
    )


def missing_venv():
    """Debian package that provides venv/ensurepip for this interpreter, if they are missing."""
    result = subprocess.run(
        [sys.executable, "-m", "ensurepip", "--version"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        import venv  # noqa: F401
    except ImportError:
        result.returncode = 1
    if result.returncode == 0:
        return []
    return ["python{}.{}-venv".format(*sys.version_info[:2])]


def _dpkg_missing(packages):
    dpkg_query = _which("dpkg-query")
    missing = []
    for package in packages:
        result = subprocess.run(
            [dpkg_query, "-W", "-f=${Status}", package],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        if result.returncode != 0 or not result.stdout.strip().endswith(" installed"):
            missing.append(package)
    return missing


def _library_missing():
    ldconfig = _which("ldconfig")
    listing = ""
    if ldconfig:
        listing = subprocess.run([ldconfig, "-p"], stdout=subprocess.PIPE, text=True).stdout
    dri_dirs = [d for d in os.environ.get("LIBGL_DRIVERS_PATH", "").split(":") if d]
    for pattern in DRI_DIRS:
        dri_dirs.extend(glob.glob(pattern))
    missing = []
    for package, _, filename in RENDER_PACKAGES:
        if filename.endswith("_dri.so"):
            found = any(os.path.exists(os.path.join(d, filename)) for d in dri_dirs)
        else:
            found = (filename + " ") in listing
        if not found:
            missing.append(package)
    return missing


def missing_render():
    """Debian names of the missing rendering packages ([] unless MUJOCO_GL is egl)."""
    if os.environ.get("MUJOCO_GL", "egl") != "egl":
        return []
    packages = [p for p, _, _ in RENDER_PACKAGES]
    if _which("dpkg-query"):
        return _dpkg_missing(packages)
    return _library_missing()


def _describe(packages):
    what = {p: desc for p, desc, _ in RENDER_PACKAGES}
    return ", ".join(
        "{} ({})".format(p, what.get(p, "venv and ensurepip for this Python")) for p in packages
    )


def _apt_install(packages):
    apt_get = _which("apt-get")
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    print("brickpile setup: installing " + " ".join(packages) + " with apt-get", flush=True)
    for cmd in (
        [apt_get, "update", "-qq"],
        [apt_get, "install", "-y", "-qq", "--no-install-recommends"] + packages,
    ):
        status = subprocess.run(cmd, env=env).returncode
        if status != 0:
            return "`apt-get {}` failed with exit status {}".format(" ".join(cmd[1:]), status)
    return None


def missing_packages():
    return missing_venv() + missing_render()


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    no_install = "--no-install" in argv
    message = check_python()
    if message:
        print(message, file=sys.stderr)
        return 1
    missing = missing_packages()
    if not missing:
        return 0
    apt_get = _which("apt-get")
    can_install = apt_get and os.geteuid() == 0 and not no_install
    failure = None
    if can_install:
        failure = _apt_install(missing)
        if failure is None:
            missing = missing_packages()
            if not missing:
                return 0
            failure = "still missing after apt-get install: " + " ".join(missing)
    lines = ["brickpile setup: missing " + _describe(missing) + "."]
    if failure:
        lines.append(failure + ".")
    if apt_get:
        lines.append("Run:  sudo apt-get install " + " ".join(missing) + "\nthen run make again.")
    else:
        lines.append(
            "Install them with your distribution's package manager (these are the Debian "
            "names), then run make again."
        )
    print("\n".join(lines), file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
