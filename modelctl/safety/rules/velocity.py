"""Joint velocity limits: |q - q_prev| <= v_max dt (the modules' speed, per cycle)."""

from __future__ import annotations

import numpy as np

from modelctl.model import RobotModel
from modelctl.safety import kernels
from modelctl.safety.rules.base import Rule
from modelctl.safety.state import SafetyState
from modelctl.safety.verdict import Status


class VelocityLimits(Rule):
    """|q_k - q_prev,k| <= scale * v_max,k * dt for every joint."""

    name = "velocity"
    status = Status.REJECTED_VELOCITY

    def __init__(self, model: RobotModel, scale: float = 1.0) -> None:
        self.names = model.joint_names
        self.vmax = model.velocity_limit * scale
        self._gap = np.empty(model.nv)
        self._dt = -1.0
        self._step = np.empty(model.nv)     # vmax * dt, recomputed when dt changes

    def _gaps(self, state: SafetyState) -> np.ndarray:
        self._steps(state.dt)
        np.subtract(state.q, state.q_prev, out=self._gap)
        np.abs(self._gap, out=self._gap)
        np.subtract(self._step, self._gap, out=self._gap)
        return self._gap

    def _steps(self, dt: float) -> np.ndarray:
        if dt != self._dt:
            np.multiply(self.vmax, dt, out=self._step)
            self._dt = dt
        return self._step

    def margin(self, state: SafetyState) -> float:
        if state.dt != self._dt:
            self._steps(state.dt)
        return kernels.step_margin(state.q, state.q_prev, self._step)

    def detail(self, state: SafetyState) -> str:
        k = int(np.argmin(self._gaps(state)))
        step = abs(state.q[k] - state.q_prev[k])
        return f"{self.names[k]} moves {step:.4f} rad in {state.dt:.4f} s, at most " \
               f"{self.vmax[k] * state.dt:.4f}"

    def bounds(self, state: SafetyState, lb: np.ndarray, ub: np.ndarray, tighten: float
               ) -> None:
        # around the previous safe configuration, state.q is where the step starts
        kernels.step_bounds(self._steps(state.dt), lb, ub)
