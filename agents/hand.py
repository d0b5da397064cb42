"""Where the Jaco's fingers go during a top-down grasp: swept volumes in the grasp-site frame.

A grasp cycle of ``BrickPile-v0`` brings the fingers down, held at the pre-close angle, from
10 cm above the grasp, then closes them to the fully closed angle. The volume they sweep is
computed from the hand model's kinematics (:func:`envs.jaco.finger_hulls`: forward kinematics of
dm_control's ``jaco_hand.xml``): the convex hulls of every finger link at consecutive joint
angles, rasterised on a voxel grid in the grasp-site frame (x the closing direction with finger 1
on +x, y across, z down along the approach). The descent part is the pre-close fingers extruded
upwards; the closing part the union over the closing angles. A signed distance field (metres,
negative inside) then gives the clearance of any point to the fingers' path.

Building the fields takes seconds per opening, so they are stored on disk once built
(:func:`cache_dir`, one ``.npz`` per opening) under a digest of everything they are built from:
the grid, the angles, the code that builds them, the hand model's files and the numerical
libraries' versions. A stored field whose digest differs is rebuilt and replaced atomically, so
two processes may build the same one at once.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
import inspect
import os
import tempfile
import warnings
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
from numba import njit

from brickpile.interface import FINGER_CLOSED, FINGER_OPEN

_VOXEL = 0.002
"""Grid resolution, metres."""

_GRID_LO = np.array([-0.14, -0.08, -0.115])
_GRID_HI = np.array([0.14, 0.08, 0.02])
"""Grid bounds in the grasp-site frame (metres): the open fingers reach 97 mm beside and 28 mm
above the grasp centre, the descent starts 100 mm above it; the margins keep clearances up to
:data:`CLEARANCE_CAP` exact inside the grid."""

CLEARANCE_CAP = 0.03
"""Clearances are reported up to this many metres (and down to minus it)."""

_SERVO_SHORT = 0.05
"""The finger servos stop up to this far (rad) short of an opening target: frictionloss 0.1 N m
over kp 2 N m/rad in the environment's finger actuators. The descent volume covers it."""

_ANGLE_STEP = 0.05
"""Closing angles are sampled this far apart (rad); consecutive samples are joined by the convex
hull of both, which contains the arc between them up to a chord error below 0.1 mm."""

CACHE_ENV = "BRICKPILE_CACHE"
"""Environment variable naming the directory the built fields are stored in (see
:func:`cache_dir`)."""

_CACHE_FORMAT = "finger-sweep 1"
"""Part of every stored field's digest: change it when the stored arrays change meaning."""

_LIBRARIES = ("numpy", "scipy", "mujoco")
"""Packages whose versions enter the digest: they compute the kinematics, hulls and distance
transforms (dm_control's model files enter it by their contents)."""


@dataclass(frozen=True)
class FingerSweep:
    """Signed distance fields of the fingers' path for one pre-close opening.

    Attributes:
        opening: The pre-close finger angle (rad).
        full: (nx, ny, nz) float32 signed distance (m) to the whole path, descent and closing.
        descent: The same for the descent alone (pre-close fingers coming down from above).
    """

    opening: float
    full: np.ndarray
    descent: np.ndarray
    _made: dict = field(init=False, repr=False, compare=False)
    """Made on first use: ``"table"``, the framed table of :func:`_framed_table` for this
    opening alone, and ``"paths"``, this sweep's :class:`FingerPaths` (the planner needs
    neither: it looks up :func:`finger_paths`)."""

    def __post_init__(self) -> None:
        if self.full.shape != self.descent.shape:
            raise ValueError(f"fields differ in shape: {self.full.shape} vs {self.descent.shape}")
        object.__setattr__(self, "_made", {})

    def _values(self, local: np.ndarray, path: np.ndarray | int) -> np.ndarray:
        """Capped clearances of (m, 3) grasp-frame points to the whole path (``path`` 0) or the
        descent (1): the framed table's cell of each point, as the kernel finds it."""
        if "table" not in self._made:
            self._made["table"] = _framed_table([self])
        table = self._made["table"]
        nx, ny, nz = table.shape[:3]
        idx = np.floor((np.asarray(local) - _GRID_LO) / _VOXEL).astype(np.int64) + 1
        np.clip(idx, 0, np.array([nx - 1, ny - 1, nz - 1]), out=idx)
        cells = ((idx[:, 0] * ny + idx[:, 1]) * nz + idx[:, 2]) * 2 + path
        raw = table.reshape(-1)[cells].astype(np.float64)
        return np.clip(raw, -CLEARANCE_CAP, CLEARANCE_CAP)

    def clearance(self, local: np.ndarray, descent_only: bool = False) -> np.ndarray:
        """Signed clearance (m, capped to +-CLEARANCE_CAP) of (m, 3) grasp-frame points."""
        return self._values(local, int(descent_only))

    def clearance_where(self, local: np.ndarray, descent_only: np.ndarray) -> np.ndarray:
        """:meth:`clearance` per point, to the descent alone where ``descent_only`` (m,) is
        true and to the whole path elsewhere."""
        return self._values(local, np.asarray(descent_only, dtype=np.int64))

    def min_clearance(
        self, points: np.ndarray, action: np.ndarray, spread: float | None = None
    ) -> float:
        """The smallest clearance of table-frame ``points`` (m, 3) from the fingers' path of a
        top-down ``action`` ``[x, y, z, yaw, ...]``: :data:`CLEARANCE_CAP` for no points.

        With ``spread`` (the object's extent along the closing line), points between the
        object's sides (|x| < spread / 2 in the grasp frame) are checked against the descent
        alone, since the closing fingers stop at the sides; without it, every point is checked
        against the descent alone. The same value as :func:`grasp_frame` then
        :meth:`clearance_where` / :meth:`clearance` and a minimum, without the temporaries
        (the kernel of :meth:`FingerPaths.min_clearances`).
        """
        a = np.asarray(action, dtype=np.float64)
        if a.ndim != 1 or len(a) < 4 or not np.all(np.isfinite(a[:4])):
            raise ValueError(f"action must be a finite [x, y, z, yaw, ...], got {a}")
        if "paths" not in self._made:
            self._made["paths"] = FingerPaths((self,))
        paths = self._made["paths"]
        out = _min_clearances(paths.codes, paths.values, [points], a[:3], a[3:4], [spread], [True])
        return float(out[0, 0, 0])


@dataclass(frozen=True)
class FingerPaths:
    """The fingers' paths of several pre-close openings in one table, for many poses at once.

    Attributes:
        sweeps: The openings' :class:`FingerSweep`, in the order of the results' axis 1.
        codes: (nx + 2, ny + 2, nz + 2, len(sweeps), 2) uint8 (uint16 if need be): per grid
            cell, framed by one cell of the cap, the index into ``values`` of each opening's
            clearance to its whole path (last index 0) and to its descent (1); ``None``: made
            from the sweeps (:func:`compact_table`).
        values: The distinct clearances (float64, capped to +-:data:`CLEARANCE_CAP`).
    """

    sweeps: tuple[FingerSweep, ...]
    codes: np.ndarray | None = field(default=None, repr=False, compare=False)
    values: np.ndarray | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.sweeps:
            raise ValueError("FingerPaths needs at least one FingerSweep")
        if self.codes is None or self.values is None:
            table = compact_table(self.sweeps)
            object.__setattr__(self, "codes", table["codes"])
            object.__setattr__(self, "values", table["values"])
        want = (*(n + 2 for n in self.sweeps[0].full.shape), len(self.sweeps), 2)
        if self.codes.shape != want or int(self.codes.max()) >= len(self.values):
            raise ValueError(f"codes must be {want} indices into values, got {self.codes.shape}")

    @property
    def openings(self) -> tuple[float, ...]:
        """The pre-close finger angles (rad), in the order of the results' axis 1."""
        return tuple(s.opening for s in self.sweeps)

    def min_clearances(
        self,
        groups: Sequence[np.ndarray],
        centre: np.ndarray,
        yaws: Sequence[float],
        spreads: Sequence[float],
        sides: Sequence[bool],
        stop_below: Sequence[float] | None = None,
    ) -> np.ndarray:
        """Smallest clearances of point groups from the fingers' paths of many top-down poses.

        Args:
            groups: Table-frame point sets (m_g, 3), finite.
            centre: The grasp centre ``[x, y, z]`` every pose shares.
            yaws: (P,) the poses' yaws.
            spreads: (P,) each pose's spread (the object's extent along its closing line).
            sides: (G,) per group: True to check its points between the object's sides against
                the descent alone and the rest against the whole path (``spread`` given to
                :meth:`FingerSweep.min_clearance`), False to check every point against the
                descent alone (``spread=None``).
            stop_below: Optional (G,) bounds: once some group g of a pose and opening has a
                clearance below ``stop_below[g]``, that pose and opening may be left there
                (its entries then hold minima over the points seen so far, no smaller than the
                exact ones, one of them below its bound); a pose whose every opening is left is
                no longer looked up.

        Returns:
            (P, len(sweeps), G) float64: entry [p, o, g] is
            ``sweeps[o].min_clearance(groups[g], [*centre, yaws[p]], spreads[p] if sides[g]
            else None)``, bit for bit, from one pass over the points (for every pose and
            opening that ``stop_below`` did not leave).

        Raises:
            ValueError: If a group is not finite (m, 3), or the poses are malformed.
        """
        stop = np.full(len(groups), -np.inf) if stop_below is None else stop_below
        return _min_clearances(self.codes, self.values, groups, centre, yaws, spreads, sides, stop)

    def min_clearances_of_poses(
        self,
        groups: Sequence[np.ndarray],
        actions: np.ndarray,
        spreads: Sequence[float],
        sides: Sequence[bool],
    ) -> np.ndarray:
        """:meth:`min_clearances` of poses that each have their own grasp centre.

        Args:
            groups, sides: As :meth:`min_clearances`.
            actions: (P, 4) top-down poses ``[x, y, z, yaw]``.
            spreads: (P,) each pose's spread.

        Returns:
            (P, len(sweeps), G) float64: entry [p] is ``min_clearances(groups, actions[p, :3],
            [actions[p, 3]], [spreads[p]], sides)[0]``, bit for bit, the groups checked and
            joined once for all the poses.

        Raises:
            ValueError: As :meth:`min_clearances`.
        """
        actions = np.asarray(actions, dtype=np.float64).reshape(-1, 4)
        if len(spreads) != len(actions):
            raise ValueError(f"{len(actions)} poses need as many spreads, got {len(spreads)}")
        pts = [_checked(points, g) for g, points in enumerate(groups)]
        joined = _joined(pts)
        out = np.full((len(actions), self.codes.shape[3], len(pts)), CLEARANCE_CAP)
        # Poses of one centre (the same bytes) in one pass, as min_clearances takes them: the
        # kernel's arithmetic for a point and a pose does not depend on the other poses.
        shared: dict[bytes, list[int]] = {}
        for p in range(len(actions)):
            shared.setdefault(actions[p, :3].tobytes(), []).append(p)
        for ps in shared.values():
            out[ps] = _min_clearances(
                self.codes, self.values, pts, actions[ps[0], :3], actions[ps, 3],
                [spreads[p] for p in ps], sides, joined=joined,
            )  # fmt: skip
        return out

    def blocking(
        self, points: np.ndarray, action: np.ndarray, spread: float, opening: int
    ) -> tuple[float, int, float]:
        """What of table-frame ``points`` (m, 3, finite) lies in the fingers' path of a
        top-down ``action`` ``[x, y, z, yaw]`` with the pre-close opening ``sweeps[opening]``,
        counted as :meth:`min_clearances` counts (the object's ``spread`` along the closing
        line): the smallest clearance from the descending fingers of the points outside the
        object's sides (|x| >= spread / 2 in the grasp frame; :data:`CLEARANCE_CAP` if none),
        how many points have a negative clearance, and the height of the highest of those
        above the grasp centre (0 if none)."""
        pts = _checked(points, 0)
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (4,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be a finite [x, y, z, yaw], got {a}")
        if not 0 <= opening < len(self.sweeps):
            raise ValueError(f"opening index {opening} is outside 0..{len(self.sweeps) - 1}")
        landing, blocked, height = _blocking_kernel(
            pts,
            a[:3],
            np.cos(a[3]),
            np.sin(a[3]),
            float(spread) / 2.0,
            self.codes[..., opening, :],
            self.values,
            _GRID_LO,
            _VOXEL,
            CLEARANCE_CAP,
        )
        return float(landing), int(blocked), float(height)


@lru_cache(maxsize=4)
def finger_paths(openings: tuple[float, ...]) -> FingerPaths:
    """The :class:`FingerPaths` of ``openings`` (rad): its table read from :func:`cache_dir`
    when stored under the digest of its sweeps, else made and stored.

    Raises:
        ValueError: If an opening is outside [FINGER_OPEN, FINGER_CLOSED).
    """
    sweeps = tuple(finger_sweep(o) for o in openings)
    h = hashlib.sha256(inspect.getsource(compact_table).encode())
    for o in openings:
        h.update(sweep_digest(o).encode())
    name = "_".join(repr(float(o)) for o in openings)
    path = cache_dir() / f"finger_paths_{name}.npz"
    table = load_or_build(path, h.hexdigest(), lambda: compact_table(sweeps))
    return FingerPaths(sweeps, table["codes"], table["values"])


def compact_table(sweeps: Sequence[FingerSweep]) -> dict[str, np.ndarray]:
    """``codes`` and ``values`` of :class:`FingerPaths` for ``sweeps``: the framed table of
    :func:`_framed_table` capped in float64, as indices into its distinct values (229 for
    :data:`agents.grasp.OPENINGS`: one byte per entry, a quarter of float32)."""
    capped = np.clip(_framed_table(sweeps).astype(np.float64), -CLEARANCE_CAP, CLEARANCE_CAP)
    values, inverse = np.unique(capped, return_inverse=True)
    dtype = np.uint8 if len(values) <= 256 else np.uint16
    return {"codes": inverse.reshape(capped.shape).astype(dtype), "values": values}


def _checked(points: np.ndarray, g: int) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must have shape (m, 3), got {p.shape} (group {g})")
    # A finite sum means every entry is finite (NaN and inf propagate); only a sum that is
    # not needs the per-entry check, which a huge finite cloud could also reach.
    if not np.isfinite(p.sum()) and not np.all(np.isfinite(p)):
        raise ValueError(f"points contain NaN or inf (group {g}); drop invalid pixels first")
    return p


def _joined(pts: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Checked point groups as one C-contiguous array and each point's group."""
    owner = np.repeat(np.arange(len(pts)), [len(p) for p in pts])
    return np.ascontiguousarray(np.concatenate(pts)), owner


def _min_clearances(
    codes, values, groups, centre, yaws, spreads, sides, stop_below=None, joined=None
) -> np.ndarray:
    """Check the inputs of :meth:`FingerPaths.min_clearances` and run its kernel
    (``joined``: the :func:`_joined` of the groups, already checked)."""
    pts = list(groups) if joined is not None else [_checked(p, g) for g, p in enumerate(groups)]
    c = np.asarray(centre, dtype=np.float64)
    yaw = np.asarray(yaws, dtype=np.float64)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"centre must be a finite [x, y, z], got {c}")
    if yaw.ndim != 1 or not np.all(np.isfinite(yaw)):
        raise ValueError(f"yaws must be finite, one per pose, got {yaw}")
    stop = np.full(len(pts), -np.inf) if stop_below is None else np.asarray(stop_below, float)
    if len(spreads) != len(yaw) or len(sides) != len(pts) or stop.shape != (len(pts),):
        raise ValueError(
            f"{len(yaw)} yaws need as many spreads (got {len(spreads)}); "
            f"{len(pts)} groups need as many sides flags (got {len(sides)}) "
            f"and stop_below bounds (got {stop.shape})"
        )
    # np.cos of each yaw alone: the value grasp_frame uses for that pose.
    cos = np.array([np.cos(v) for v in yaw])
    sin = np.array([np.sin(v) for v in yaw])
    # Half the spread where a group is checked against the object's sides, inf elsewhere.
    half = np.full((len(yaw), len(pts)), np.inf)
    for p, spread in enumerate(spreads):
        if spread is not None:
            half[p, np.asarray(sides, dtype=bool)] = float(spread) / 2.0
    out = np.full((len(yaw), codes.shape[3], len(pts)), CLEARANCE_CAP)
    if pts:
        every, owner = _joined(pts) if joined is None else joined
        _clearance_kernel(
            every, owner, c, cos, sin, half, stop, codes, values, _GRID_LO, _VOXEL, out
        )
    return out


@njit(cache=True)
def _clearance_kernel(
    pts, owner, centre, cos, sin, half, stop, codes, values, lo, voxel, out
):  # pragma: no cover
    """Kernel of :meth:`FingerPaths.min_clearances`, lowering ``out`` (P, O, G) in place.

    Per point and pose: the grasp frame's arithmetic of :func:`grasp_frame` and the cell of
    ``FingerSweep._values`` (same operations in the same order, so the same float64 values),
    then every opening's value from that one cell (``values[codes[...]]``: the capped float64
    values). Points on the table's frame (beyond the grid) are skipped: their clearance is the
    cap, which lowers no minimum. A pose and opening with a value below its group's ``stop``
    bound is left; a pose with every opening left is skipped, and the pass ends when all are.
    """
    nx, ny, nz = codes.shape[0] - 1, codes.shape[1] - 1, codes.shape[2] - 1
    n_open = codes.shape[3]
    left = np.zeros((cos.shape[0], n_open), dtype=np.bool_)
    open_left = np.zeros(cos.shape[0], dtype=np.int64)
    poses_left = 0
    for k in range(pts.shape[0]):
        if poses_left == cos.shape[0]:
            break
        g = owner[k]
        rx, ry, rz = pts[k, 0] - centre[0], pts[k, 1] - centre[1], pts[k, 2] - centre[2]
        fm = np.floor((-rz - lo[2]) / voxel) + 1.0
        if not 0.0 < fm < nz:
            continue
        m = int(fm)
        for p in range(cos.shape[0]):
            if open_left[p] == n_open:
                continue
            lx = cos[p] * rx + sin[p] * ry
            ly = sin[p] * rx - cos[p] * ry
            fi = np.floor((lx - lo[0]) / voxel) + 1.0
            fj = np.floor((ly - lo[1]) / voxel) + 1.0
            if not (0.0 < fi < nx and 0.0 < fj < ny):
                continue
            i, j = int(fi), int(fj)
            path = 1 if abs(lx) < half[p, g] else 0
            for o in range(n_open):
                v = values[codes[i, j, m, o, path]]
                if v < out[p, o, g]:
                    out[p, o, g] = v
                    if v < stop[g] and not left[p, o]:
                        left[p, o] = True
                        open_left[p] += 1
                        if open_left[p] == n_open:
                            poses_left += 1


@njit(cache=True)
def _blocking_kernel(pts, centre, c, s, half, codes, values, lo, voxel, cap):  # pragma: no cover
    """Kernel of :meth:`FingerPaths.blocking` (``codes`` of one opening: (nx, ny, nz, 2)):
    the cells of :func:`_clearance_kernel`, the landing minimum, the count and height."""
    nx, ny, nz = codes.shape[0] - 1, codes.shape[1] - 1, codes.shape[2] - 1
    landing, blocked, height = cap, 0, 0.0
    for k in range(pts.shape[0]):
        rx, ry, rz = pts[k, 0] - centre[0], pts[k, 1] - centre[1], pts[k, 2] - centre[2]
        lx = c * rx + s * ry
        ly = s * rx - c * ry
        fi = np.floor((lx - lo[0]) / voxel) + 1.0
        fj = np.floor((ly - lo[1]) / voxel) + 1.0
        fm = np.floor((-rz - lo[2]) / voxel) + 1.0
        if not (0.0 < fi < nx and 0.0 < fj < ny and 0.0 < fm < nz):
            continue
        i, j, m = int(fi), int(fj), int(fm)
        between = abs(lx) < half
        if not between:
            landing = min(landing, values[codes[i, j, m, 1]])
        if values[codes[i, j, m, 1 if between else 0]] < 0.0:
            blocked += 1
            height = max(height, rz)
    return landing, blocked, height


def _framed_table(sweeps: Sequence[FingerSweep]) -> np.ndarray:
    """(nx + 2, ny + 2, nz + 2, len(sweeps), 2) float32: each sweep's ``full`` (last index 0)
    and ``descent`` (1) side by side per cell, framed by one cell beyond the cap, so that a
    lookup is a clipped index (points beyond the grid land on the frame) and one cell holds
    every opening's values. Lookups cap the float32 values to +-CLEARANCE_CAP in float64 (the
    frame holds twice the cap: float32(CLEARANCE_CAP) lies below the float64 cap)."""
    nx, ny, nz = sweeps[0].full.shape
    shape = (nx + 2, ny + 2, nz + 2, len(sweeps), 2)
    table = np.full(shape, 2.0 * CLEARANCE_CAP, dtype=np.float32)
    for o, sweep in enumerate(sweeps):
        if sweep.full.shape != (nx, ny, nz):
            raise ValueError(f"sweeps differ in shape: {sweep.full.shape} vs {(nx, ny, nz)}")
        table[1:-1, 1:-1, 1:-1, o, 0] = sweep.full
        table[1:-1, 1:-1, 1:-1, o, 1] = sweep.descent
    return table


def grasp_frame(points: np.ndarray, action: np.ndarray) -> np.ndarray:
    """Table-frame points (m, 3) in the grasp-site frame of a top-down ``[x, y, z, yaw]``.

    The site's axes in the table frame are x = (cos yaw, sin yaw, 0), y = (sin yaw, -cos yaw, 0),
    z = (0, 0, -1) (``envs.ik.top_down_rotation``).
    """
    c, s = np.cos(action[3]), np.sin(action[3])
    rel = np.asarray(points, dtype=np.float64) - np.asarray(action[:3], dtype=np.float64)
    return np.c_[c * rel[:, 0] + s * rel[:, 1], s * rel[:, 0] - c * rel[:, 1], -rel[:, 2]]


@lru_cache(maxsize=8)
def finger_sweep(opening: float) -> FingerSweep:
    """The fingers' path for a pre-close ``opening`` (rad): read from :func:`cache_dir` when
    stored there under the current digest, else built and stored.

    Raises:
        ValueError: If ``opening`` is outside [FINGER_OPEN, FINGER_CLOSED).
    """
    if not FINGER_OPEN <= opening < FINGER_CLOSED:
        raise ValueError(f"opening={opening} is outside [{FINGER_OPEN}, {FINGER_CLOSED}) rad")
    opening = float(opening)
    path = cache_dir() / f"finger_sweep_{opening!r}.npz"
    fields = load_or_build(path, sweep_digest(opening), lambda: _build_fields(opening))
    return FingerSweep(opening, fields["full"], fields["descent"])


def cache_dir() -> Path:
    """Where built finger-sweep fields are stored: ``$BRICKPILE_CACHE`` if set, else
    ``$XDG_CACHE_HOME/brickpile``, else ``~/.cache/brickpile``."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "brickpile"


def sweep_digest(opening: float) -> str:
    """SHA-256 (hex) of everything :func:`finger_sweep`'s fields for ``opening`` are built
    from: the grid and angle constants, the building code, the hand model's files, the
    versions of the libraries that compute them."""
    return hashlib.sha256(f"{_inputs_digest()} {float(opening)!r}".encode()).hexdigest()


def _package_dir(name: str) -> Path:
    """Where an installed package lives, found without importing it (``envs`` would load
    MuJoCo and Gymnasium)."""
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        raise ValueError(f"package {name!r} is not installed")
    return Path(next(iter(spec.submodule_search_locations)))


@lru_cache(maxsize=1)
def _inputs_digest() -> str:
    """The part of :func:`sweep_digest` that every opening shares.

    Read from files and package metadata only, so that loading stored tables imports no
    simulator: the hand model's kinematics (``envs/jaco.py``) and dm_control's Kinova files.
    """
    h = hashlib.sha256(_CACHE_FORMAT.encode())
    constants = (_VOXEL, *_GRID_LO, *_GRID_HI, _SERVO_SHORT, _ANGLE_STEP)
    h.update(repr((constants, FINGER_OPEN, FINGER_CLOSED)).encode())
    for fn in (_build_fields, _fill_between, _signed_distance):
        h.update(inspect.getsource(fn).encode())
    h.update((_package_dir("envs") / "jaco.py").read_bytes())
    model = _package_dir("dm_control") / "third_party" / "kinova"
    for f in sorted(p for p in model.rglob("*") if p.is_file()):
        h.update(f.relative_to(model).as_posix().encode())
        h.update(f.read_bytes())
    versions = [importlib.metadata.version(name) for name in _LIBRARIES]
    h.update(repr(versions).encode())
    return h.hexdigest()


def load_or_build(
    path: Path, digest: str, build: Callable[[], dict[str, np.ndarray]]
) -> dict[str, np.ndarray]:
    """The arrays stored at ``path`` (an ``.npz``) if it holds ``digest``, else ``build()``'s,
    stored there atomically (a temporary file in the same directory, then ``os.replace``):
    a reader sees the old file or the new one, never part of one, and processes building at
    once each store a complete file. A file that cannot be read is rebuilt; a directory that
    cannot be written to leaves the arrays unstored, with a warning."""
    try:
        with np.load(path, allow_pickle=False) as stored:
            if "digest" in stored.files and str(stored["digest"]) == digest:
                return {k: stored[k] for k in stored.files if k != "digest"}
    except FileNotFoundError:
        pass
    except (OSError, ValueError, EOFError, zipfile.BadZipFile):
        pass  # damaged or foreign: rebuilt below
    arrays = build()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, digest=np.array(digest), **arrays)
            os.chmod(tmp, 0o644)  # mkstemp makes it private; the fields are not secret
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError as err:
        warnings.warn(f"finger-sweep fields not stored at {path}: {err}", stacklevel=2)
    return arrays


def _build_fields(opening: float) -> dict[str, np.ndarray]:
    """The signed distance fields ``full`` and ``descent`` of :class:`FingerSweep`."""
    shape = tuple(np.round((_GRID_HI - _GRID_LO) / _VOXEL).astype(int))
    centres = [_GRID_LO[k] + _VOXEL * (np.arange(shape[k]) + 0.5) for k in range(3)]
    low = max(FINGER_OPEN, opening - _SERVO_SHORT)
    pre = np.zeros(shape, bool)
    _fill_between(pre, centres, low, opening)
    # Descent: every cell above a pre-close finger cell (smaller z in the site frame) is swept.
    descent = np.flip(np.maximum.accumulate(np.flip(pre, axis=2), axis=2), axis=2)
    full = descent.copy()
    n = int(np.ceil((FINGER_CLOSED - low) / _ANGLE_STEP))
    angles = np.linspace(low, FINGER_CLOSED, n + 1)
    for a, b in zip(angles[:-1], angles[1:], strict=True):
        _fill_between(full, centres, float(a), float(b))
    return {"full": _signed_distance(full), "descent": _signed_distance(descent)}


def _fill_between(grid: np.ndarray, centres: list[np.ndarray], a: float, b: float) -> None:
    """Mark the cells inside each finger link's hull spanning angles a and b."""
    from scipy.spatial import ConvexHull  # only building needs it: stored fields load without

    from envs.jaco import finger_hulls  # the hand model's kinematics: MuJoCo, only when building

    for va, vb in zip(finger_hulls(a), finger_hulls(b), strict=True):
        pts = np.concatenate([va, vb])
        hull = ConvexHull(pts)
        lo = (
            np.searchsorted(centres[0], pts[:, 0].min()),
            np.searchsorted(centres[1], pts[:, 1].min()),
            np.searchsorted(centres[2], pts[:, 2].min()),
        )
        hi = (
            np.searchsorted(centres[0], pts[:, 0].max()),
            np.searchsorted(centres[1], pts[:, 1].max()),
            np.searchsorted(centres[2], pts[:, 2].max()),
        )
        if any(h <= lo_ for lo_, h in zip(lo, hi, strict=True)):
            continue
        gx, gy, gz = np.meshgrid(
            centres[0][lo[0] : hi[0]],
            centres[1][lo[1] : hi[1]],
            centres[2][lo[2] : hi[2]],
            indexing="ij",
        )
        cells = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
        inside = np.all(cells @ hull.equations[:, :3].T + hull.equations[:, 3] <= 0.0, axis=1)
        block = grid[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]
        block |= inside.reshape(block.shape)


def _signed_distance(occupied: np.ndarray) -> np.ndarray:
    from scipy import ndimage  # only building needs it: stored fields load without

    outside = ndimage.distance_transform_edt(~occupied) * _VOXEL
    inside = ndimage.distance_transform_edt(occupied) * _VOXEL
    return np.where(occupied, -inside, outside).astype(np.float32)
