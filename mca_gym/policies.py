"""The scripted MCA expert as an SB3-style policy: ``predict(obs, state, episode_start)``.

The expert acts on the **observation alone** (DESIGN section 4) through
:class:`mca_gym.controllers.mca.MCA`: odometry from the observed (v, w), a map of the obstacles
seen so far, and the supervisor's rules. Its per-env memory lives in the returned ``state`` and
is reset by ``episode_start``, so one policy object drives a single env, a vector env
(``gym.make_vec``) or an SB3 ``VecEnv``, and ``evaluate_policy`` scores it like PPO.

**Controller facts belong to the policy.** A policy with controller modes returns a state with
three documented per-env fields, which ``mca_gym.evaluation`` hands to the metrics module:

=============  =====================================================================
``modes``      (N,) int: the ``Mode`` that produced this call's action
``lyapunov``   (N,) float: V of that controller (V1 [m^2] or V2 [rad^2])
``avoided``    (N,) int: the policy's own id of the avoided obstacle, -1 in attraction
=============  =====================================================================
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mca_gym.actions import from_command
from mca_gym.config import EnvConfig, make_env_config
from mca_gym.controllers.mca import MCA
from mca_gym.controllers.memory import MCAMemory
from mca_gym.controllers.mode import Mode
from mca_gym.controllers.supervisor import SupervisorConfig
from mca_gym.sensors import ObservationLayout


def mca_for(
    env_config: EnvConfig,
    layout: ObservationLayout,
    config: SupervisorConfig | None = None,
    attraction: str = "lyapunov",
) -> MCA:
    """The MCA matched to an env: its dt, speed limits, lidar range and beam angles.

    Raises:
        ValueError: the env observes no obstacle slots (``sensor.n_obstacles = 0``): the MCA maps obstacles from them.
    """
    if env_config.sensor.n_obstacles == 0:
        raise ValueError("the MCA reads obstacles from the observation's slots; sensor.n_obstacles = 0 leaves none")
    robot = env_config.robot
    return MCA(
        env_config.dt, robot.v_max, robot.w_max, env_config.sensor.lidar_range, layout.beam_angles, config, attraction
    )


class ControllerState:
    """Per-env state of a policy with controller modes; subclasses say how to read one env's."""

    def _controller(self, i: int) -> tuple[int, float, int]:
        """(mode, V of the active controller, avoided obstacle id or -1) of env i."""
        raise NotImplementedError

    def __len__(self) -> int:
        raise NotImplementedError

    @property
    def modes(self) -> np.ndarray:
        """Active controller per env (``Mode`` values)."""
        return np.array([self._controller(i)[0] for i in range(len(self))], dtype=np.int64)

    @property
    def lyapunov(self) -> np.ndarray:
        """V of the active controller per env (V1 [m^2] or V2 [rad^2])."""
        return np.array([self._controller(i)[1] for i in range(len(self))], dtype=np.float64)

    @property
    def avoided(self) -> np.ndarray:
        """The policy's own id of the avoided obstacle per env, -1 in attraction."""
        return np.array([self._controller(i)[2] for i in range(len(self))], dtype=np.int64)


@dataclass
class ExpertState(ControllerState):
    """Per-env memory of the expert, returned and taken back by ``predict``."""

    memory: MCAMemory
    ended: np.ndarray
    """Next-step autoreset only: env i returned its terminal observation; it starts anew at the next call."""

    def __len__(self) -> int:
        return len(self.memory)

    @property
    def modes(self) -> np.ndarray:
        return np.where(self.ended, int(Mode.UNKNOWN), self.memory.mode)

    @property
    def lyapunov(self) -> np.ndarray:
        return np.where(self.ended, 0.0, self.memory.lyapunov)

    @property
    def avoided(self) -> np.ndarray:
        return np.where(self.ended, -1, self.memory.active)


def env_facts(env: Any) -> tuple[EnvConfig, ObservationLayout, bool]:
    """(config, observation layout, next-step autoreset?) of a single env, a vector env or an SB3 VecEnv.

    Raises:
        ValueError: ``env`` is none of these, or not an mca-gym env.
    """
    target = env
    if hasattr(env, "get_attr") and not hasattr(env, "layout"):  # SB3 VecEnv (same-step autoreset)
        return env.get_attr("config", [0])[0], env.get_attr("layout", [0])[0], False
    if hasattr(env, "envs") and not hasattr(env, "layout"):  # Gymnasium's SyncVectorEnv over single envs
        target = env.envs[0]
    base = getattr(target, "unwrapped", target)
    if not (hasattr(base, "config") and hasattr(base, "layout")):
        raise ValueError(f"{type(env).__name__} is not an mca-gym env (no config and observation layout)")
    mode = getattr(env, "metadata", {}).get("autoreset_mode")
    next_step = hasattr(env, "num_envs") and not hasattr(env, "get_attr") and str(mode).endswith("NEXT_STEP")
    return base.config, base.layout, next_step


def policy_inputs(
    layout: ObservationLayout, observation: Any, episode_start: Any
) -> tuple[np.ndarray, bool, np.ndarray]:
    """(observations (N, D) float64, whether a batch was passed, episode starts (N,) bool) of a ``predict`` call.

    ``episode_start`` None means every env starts (the first call).

    Raises:
        ValueError: the observations are not finite rows of ``layout.size`` entries.
    """
    obs = np.asarray(observation, dtype=np.float64)
    batched = obs.ndim == 2
    obs = np.atleast_2d(obs)
    if obs.ndim != 2 or obs.shape[1] != layout.size or not np.isfinite(obs).all():
        raise ValueError(f"observation must be finite with {layout.size} entries per env, got shape {obs.shape}")
    n = obs.shape[0]
    starts = np.ones(n, dtype=bool) if episode_start is None else np.asarray(episode_start, dtype=bool).reshape(n)
    return obs, batched, starts


class ExpertPolicy:
    """Adouane's limit-cycle MCA (Lyapunov attraction + limit-cycle avoidance + supervisor).

    ``episode_start`` follows SB3: True at env i where the last step ended an episode (``done``),
    and at the first call. Under Gymnasium's next-step autoreset (``next_step_autoreset``, set by
    :meth:`for_env` from a vector env's metadata) the observation returned with ``done`` is the
    terminal one and the env ignores the next action; the expert then returns a stop command for
    that env and starts its new episode at the following call, on the reset observation.

    Args:
        env_config: the env's config (``env.unwrapped.config``), for the observation scaling,
            the speed limits and dt. Defaults to ``EnvConfig()``.
        config: supervisor and controller parameters.
        attraction: ``"lyapunov"`` (u = -K M^-1 e) or ``"pid"`` (the report's PID variant).
        layout: the env's observation layout (``env.unwrapped.layout``); default: the one of
            ``env_config`` without the supervisor task's previous-mode entries.
        next_step_autoreset: read ``episode_start`` as described above.
    """

    def __init__(
        self,
        env_config: EnvConfig | dict[str, Any] | None = None,
        config: SupervisorConfig | None = None,
        attraction: str = "lyapunov",
        layout: ObservationLayout | None = None,
        next_step_autoreset: bool = False,
    ) -> None:
        self.env_config = env_config if isinstance(env_config, EnvConfig) else make_env_config(env_config)
        self.layout = layout or ObservationLayout(self.env_config.sensor, self.env_config.robot)
        self.mca = mca_for(self.env_config, self.layout, config, attraction)
        self.config = self.mca.config
        self.attraction = attraction
        self.next_step_autoreset = next_step_autoreset

    @classmethod
    def for_env(cls, env: Any, **kwargs: Any) -> ExpertPolicy:
        """An expert matched to ``env`` (single, vector or SB3 VecEnv): config, layout, autoreset mode."""
        config, layout, next_step = env_facts(env)
        return cls(config, layout=layout, next_step_autoreset=next_step, **kwargs)

    def predict(
        self,
        observation: np.ndarray,
        state: ExpertState | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, ExpertState]:
        """Actions for one observation (D,) or a batch (B, D); SB3's ``predict`` contract."""
        obs, batched, starts = policy_inputs(self.layout, observation, episode_start)
        n = obs.shape[0]
        if state is None or len(state) != n:
            state = ExpertState(MCAMemory(n), np.zeros(n, dtype=bool))
        started = state.memory.started
        if self.next_step_autoreset:  # the observation with done is the terminal one: stop, start anew next call
            fresh, terminal = state.ended.copy(), ~state.ended & starts & started
        else:
            fresh, terminal = starts & started, np.zeros(n, dtype=bool)
        state.memory.clear(fresh)
        state.ended = terminal
        acting = np.flatnonzero(~terminal)
        commands = np.zeros((n, 2))
        commands[acting] = self.mca.act(state.memory, acting, self.layout.decode(obs))
        actions = from_command(commands[:, 0], commands[:, 1], self.env_config.robot)
        return (actions if batched else actions[0]), state
