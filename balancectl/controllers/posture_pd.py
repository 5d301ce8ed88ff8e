"""The baseline: gravity compensation on the contacts + joint PD about the home posture.

    tau = g_j - J_j^T f_g + K_p (q_j^d - q_j) - K_d q_j_dot

where f_g is the minimum-norm set of contact wrenches that carries the robot's weight in static
equilibrium (base rows of the equations of motion at rest: J_b^T f_g = g_b), so that the PD only
corrects errors instead of holding the weight. Not from either paper: the runner's test controller.
"""

from __future__ import annotations

import numpy as np

from balancectl.controllers.base import (
    Command,
    ControlContext,
    Controller,
    broadcast_gain,
)
from balancectl.controllers.posture_pd_settings import PosturePDGainSettings, PosturePDSettings
from balancectl.model.pinocchio_model import ModelQuantities
from balancectl.model.state import RobotState


class PosturePD(Controller):
    type_name = "posture_pd"
    settings_model = PosturePDSettings
    actuation = "torque"

    def __init__(self, ctx: ControlContext) -> None:
        super().__init__(ctx)
        names = ctx.robot.config.joints
        gains: PosturePDGainSettings = ctx.settings.gains  # type: ignore[attr-defined]
        self.kp = broadcast_gain(gains.kp, self.n, names, "controller.gains.kp")
        self.kd = broadcast_gain(gains.kd, self.n, names, "controller.gains.kd")
        self.q_d = ctx.robot.config.q_home.copy()  # q_j^d: the home posture

    def reset(self, t: float, state: RobotState, mq: ModelQuantities) -> None:
        """Nothing to set up: q_j^d is the robot's home posture."""

    def step(self, t: float, state: RobotState, mq: ModelQuantities) -> Command:
        feet = self.ctx.contact_feet
        tau = mq.g[6:] + self.kp * (self.q_d - state.q_j) - self.kd * state.dq_j
        if feet:
            J = mq.stacked_feet(feet)[0]  # (6c, 6+n)
            f_g = np.linalg.lstsq(J[:, :6].T, mq.g[:6], rcond=None)[0]
            tau = tau - J[:, 6:].T @ f_g
        return Command(tau=tau, q_j_desired=self.q_d, com_desired=np.full(3, np.nan))
