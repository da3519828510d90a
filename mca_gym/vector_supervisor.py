"""``MCASupervisorVectorEnv``: N worlds of ``MCA-LimitCycle-Supervisor-v0`` (discrete controller choice).

The worlds step as in :class:`mca_gym.vector.MCAVectorEnv`; the MCA supervisor runs on every
world's observation at once (:class:`mca_gym.controllers.mca.MCA`), and the chosen controller of
each world through :func:`mca_gym.envs.supervisor_env.mode_command`, the single env's own code.
That part is a Python loop over the worlds, so this task steps at a few microseconds per world
more than the batched core.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from mca_gym.controllers.memory import MCAMemory
from mca_gym.controllers.mode import Mode
from mca_gym.envs.supervisor_env import mode_command
from mca_gym.metrics import ControllerTracker
from mca_gym.policies import mca_for
from mca_gym.vector import MCAVectorEnv


class MCASupervisorVectorEnv(MCAVectorEnv):
    """N worlds of the learned-supervisor task; actions (N,) controller ids 0, 1, 2 (``Mode``)."""

    _observes_previous_mode = True
    _reward_names = (*MCAVectorEnv._reward_names, "switch")

    def __init__(self, num_envs: int, **kwargs: Any) -> None:
        super().__init__(num_envs, **kwargs)
        self._memory = MCAMemory(self.num_envs)
        self._controllers = [ControllerTracker() for _ in range(self.num_envs)]
        self._mca = mca_for(self.config, self.layout)
        self._previous = self.layout.slices["previous_mode"].start
        n = self.num_envs
        self._switched = np.zeros(n, dtype=bool)
        self._mode = np.full(n, int(Mode.UNKNOWN))
        self._lyapunov, self._avoided = np.zeros(n), np.full(n, -1)

    def _define_action_space(self) -> None:
        self.single_action_space = spaces.Discrete(3)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def _commands(self, actions: Any, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Validated controller ids (N,) -> each world's (v [m/s], w [rad/s]) from its MCA."""
        modes = self._modes(actions)
        n = self.num_envs
        v, w = np.zeros(n), np.zeros(n)
        rows = np.flatnonzero(active)
        self._mca.act(self._memory, rows, self.layout.decode(self._obs))
        self._switched[:] = False
        for i in rows.tolist():
            mode = Mode(int(modes[i]))
            v[i], w[i], self._lyapunov[i], self._avoided[i] = mode_command(
                self._mca, self._memory, i, mode, tuple(self._pose[i]), self._scenarios[i]
            )
            self._switched[i] = self._controllers[i].step(mode, int(self._avoided[i]))
            self._mode[i] = mode
        return v, w

    def _modes(self, actions: Any) -> np.ndarray:
        values = np.asarray(actions)
        if values.shape != (self.num_envs,) or values.dtype.kind not in "iuf":
            raise ValueError(f"actions must be {self.num_envs} controller ids 0, 1 or 2, got {actions!r}")
        bad = np.flatnonzero(~np.isin(values, (0, 1, 2)))
        if len(bad):
            raise ValueError(
                f"actions must be controller ids 0 (attraction), 1 (avoid cw) or 2 (avoid ccw); "
                f"row(s) {bad.tolist()} hold {values[bad].tolist()}"
            )
        return values.astype(np.int64)

    def _controller_terms(self, active: np.ndarray) -> dict[str, np.ndarray]:
        return {"switch": np.where(active & self._switched, self.config.reward.switch, 0.0)}

    def _start_controllers(self, mask: np.ndarray) -> None:
        self._memory.clear(mask)
        for i in np.flatnonzero(mask):
            self._controllers[i] = ControllerTracker()
        self._mode[mask] = int(Mode.UNKNOWN)
        self._lyapunov[mask], self._avoided[mask] = 0.0, -1

    def _observe(self, mask: np.ndarray) -> None:
        super()._observe(mask)  # the sensors leave the previous-mode entries at zero
        for i in np.flatnonzero(mask):
            mode = self._controllers[i].mode
            if mode != Mode.UNKNOWN:
                self._obs[i, self._previous + mode] = 1.0

    def _controller_info(self, mask: np.ndarray) -> dict[str, Any]:
        values = {
            "mode": self._mode.copy(),
            "switches": np.array([c.switches for c in self._controllers], dtype=np.int64),
            "lyapunov": self._lyapunov.copy(),
            "avoided": self._avoided.copy(),
        }
        info: dict[str, Any] = {}
        for key, value in values.items():
            info[key], info[f"_{key}"] = value, mask.copy()
        return info
