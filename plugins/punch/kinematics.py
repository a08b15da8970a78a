"""One Pinocchio pass per control step for the punch controller: the Jacobians and placements it needs.

:meth:`PunchKinematics.update` runs ``computeJointJacobians`` (forward kinematics and every joint Jacobian) and
``updateFramePlacements`` once, then reads the sole, hand and CoM quantities from that pass, with the frame ids
looked up once at construction. Each figure is bit-for-bit what the :class:`~pipeline.robot.model.Robot` helpers
(``frame_jacobian``, ``frame_placement``, ``com``, ``com_jacobian``) return for the same ``q``, which redo the
kinematics per call. It owns its own Pinocchio data, so it does not disturb ``robot.data``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pipeline.control.double_support import sole_frames
from pipeline.robot.model import Robot

Vec = NDArray[np.float64]


class PunchKinematics:
    """Support-sole, other-sole, hand and CoM kinematics of ``robot`` at one configuration."""

    def __init__(self, robot: Robot, hand_frame: str, support: str = "right") -> None:
        frames = sole_frames(robot)
        other = "left" if support == "right" else "right"
        self._model: Any = robot.model
        self._data: Any = robot.model.createData()
        self._support = robot.frame_id(frames[support])
        self._other = robot.frame_id(frames[other])
        self._pelvis = robot.frame_id(robot.description.base_body)
        self._hand = robot.frame_id(hand_frame)
        n = robot.nv
        self.j_support: Vec = np.zeros((6, n))
        """(6, nv) world-aligned Jacobian of the support sole (linear rows first)."""
        self.j_stack: Vec = np.zeros((9, n))
        """(9, nv) :attr:`j_other` over :attr:`j_com`, one array (the controller reduces both by one product)."""
        self.j_other: Vec = self.j_stack[:6]
        """(6, nv) the same of the other sole (a view of :attr:`j_stack`)."""
        self.j_com: Vec = self.j_stack[6:]
        """(3, nv) CoM Jacobian (a view of :attr:`j_stack`)."""
        self.com: Vec = np.zeros(3)
        """(3,) [m] CoM, world."""
        self.hand: Vec = np.zeros(3)
        """(3,) [m] the hand from the pelvis, pelvis frame."""
        self.j_hand: Vec = np.zeros((3, robot.n))
        """(3, n) its Jacobian on the joints (the base held), pelvis frame."""

    def update(self, q: Vec) -> None:
        """Recompute every attribute at ``q`` (nq,) (a finite float array; not checked); :attr:`j_stack` and its views
        are overwritten in place, the other attributes are new arrays."""
        m, d = self._model, self._data
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        lwa = pin.LOCAL_WORLD_ALIGNED
        self.j_support = pin.getFrameJacobian(m, d, self._support, lwa)
        self.j_other[:] = pin.getFrameJacobian(m, d, self._other, lwa)
        self.com = np.array(pin.centerOfMass(m, d, False))
        self.j_com[:] = pin.jacobianCenterOfMass(m, d, False)
        pelvis, hand = d.oMf[self._pelvis], d.oMf[self._hand]
        rot_t = pelvis.rotation.T
        self.hand = rot_t @ (hand.translation - pelvis.translation)
        self.j_hand = rot_t @ pin.getFrameJacobian(m, d, self._hand, lwa)[:3, 6:]
