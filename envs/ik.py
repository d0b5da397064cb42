"""Inverse kinematics of the Jaco's grasp centre: damped least squares on ``mj_jacSite``.

The task is a full pose: the grasp-centre site at a position, with its z axis (the approach
direction) and x axis (the direction the fingers close along) given. Position and orientation
errors are stacked, the rotation rows weighted by ``_ROT_WEIGHT``, and each iteration takes the
damped least-squares step ``dq = J^T (J J^T + lambda^2 I)^-1 e``, clipped to the joint limits.
The settings (lambda = 0.03, rotation weight 0.3) are those of the grasp prototype run before
this project on the same dm_control Jaco model (MuJoCo 4.0.1): warm-started, at most 20
iterations per 10 ms, it converged to 0.1 mm every time from the top-down seed pose, and stalled
18 cm off from a bad seed (the two wrist branches, q5 ~ +-0.94).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

_DAMPING = 0.03
_ROT_WEIGHT = 0.3
_MAX_ITERATIONS = 200
# Converged when the position error is below this (m) and the orientation error below _ROT_TOL.
_POS_TOL = 1e-4
_ROT_TOL = 1e-3  # rad
# Largest joint change per iteration, rad (keeps the linearisation honest far from the goal).
_MAX_STEP = 0.2


@dataclass(frozen=True)
class IKResult:
    """Outcome of :func:`solve_ik`.

    Attributes:
        qpos: (6,) arm joint angles found.
        pos_error: Remaining position error, m.
        rot_error: Remaining orientation error, rad.
        converged: Whether both errors are within tolerance.
        iterations: Iterations used.
    """

    qpos: np.ndarray
    pos_error: float
    rot_error: float
    converged: bool
    iterations: int


def top_down_rotation(yaw: float) -> np.ndarray:
    """Rotation (3, 3) of the grasp-centre site for a top-down grasp closing along ``yaw``.

    Columns are the site's axes in the table frame: x = (cos yaw, sin yaw, 0) (closing
    direction), z = (0, 0, -1) (approach, pointing down), y = z x x.
    """
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])


class ArmIK:
    """IK solver on a private ``MjData`` so that it never disturbs the simulation.

    Args:
        model: The compiled scene.
        site: Site id of the grasp centre.
        arm_qpos: qpos addresses of the six arm joints.
        arm_dof: dof addresses of the six arm joints.
        joints: Joint ids of the six arm joints (for limits).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        site: int,
        arm_qpos: np.ndarray,
        arm_dof: np.ndarray,
        joints: np.ndarray,
    ) -> None:
        self._model = model
        self._data = mujoco.MjData(model)
        self._site = int(site)
        self._qadr = np.asarray(arm_qpos)
        self._dof = np.asarray(arm_dof)
        limited = model.jnt_limited[joints].astype(bool)
        rng = model.jnt_range[joints]
        self._lo = np.where(limited, rng[:, 0], -np.inf)
        self._hi = np.where(limited, rng[:, 1], np.inf)
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))

    def forward(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Grasp-centre position (3,) and rotation (3, 3) for arm joint angles ``qpos``."""
        self._data.qpos[self._qadr] = qpos
        mujoco.mj_kinematics(self._model, self._data)
        return (
            self._data.site_xpos[self._site].copy(),
            self._data.site_xmat[self._site].reshape(3, 3).copy(),
        )

    def solve(
        self,
        target_pos: np.ndarray,
        target_rot: np.ndarray,
        q0: np.ndarray,
        max_iterations: int = _MAX_ITERATIONS,
    ) -> IKResult:
        """Joint angles that put the grasp centre at ``target_pos`` with ``target_rot``.

        Args:
            target_pos: (3,) position, table frame.
            target_rot: (3, 3) rotation (columns: site axes in the table frame).
            q0: (6,) starting joint angles (warm start).
            max_iterations: Bound on iterations.
        """
        target_pos = np.asarray(target_pos, float)
        q = np.clip(np.asarray(q0, float).copy(), self._lo, self._hi)
        m, d = self._model, self._data
        weight = np.array([1.0, 1.0, 1.0, _ROT_WEIGHT, _ROT_WEIGHT, _ROT_WEIGHT])
        pos_err = rot_err = np.inf
        it = 0
        for it in range(1, max_iterations + 1):
            d.qpos[self._qadr] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            rot = d.site_xmat[self._site].reshape(3, 3)
            e_pos = target_pos - d.site_xpos[self._site]
            e_rot = 0.5 * np.sum(np.cross(rot.T, np.asarray(target_rot).T), axis=0)
            pos_err, rot_err = float(np.linalg.norm(e_pos)), float(np.linalg.norm(e_rot))
            if pos_err < _POS_TOL and rot_err < _ROT_TOL:
                return IKResult(q, pos_err, rot_err, True, it - 1)
            mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self._site)
            jac = np.vstack([self._jacp[:, self._dof], self._jacr[:, self._dof]]) * weight[:, None]
            err = np.concatenate([e_pos, e_rot]) * weight
            dq = jac.T @ np.linalg.solve(jac @ jac.T + _DAMPING**2 * np.eye(6), err)
            biggest = np.max(np.abs(dq))
            if biggest > _MAX_STEP:
                dq *= _MAX_STEP / biggest
            q = np.clip(q + dq, self._lo, self._hi)
        return IKResult(q, pos_err, rot_err, False, it)
