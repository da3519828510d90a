"""gLC* as a policy (plan on the known map, follow with the MCA's controllers), and Figure 16.

    python -m baselines.glc --figures out/            # the 5-obstacle gLC* map
    python -m baselines.glc --scenario report-two-obstacles --figures out/

The follower (limit_cycle_mca.md section 5.6): for a limit-cycle waypoint it runs the avoidance
controller around the planned obstacle with the planned direction and mu; it moves to the next
waypoint when it crosses the obstacle's x' = 0 line, or, when the next waypoint is the final
straight segment, as soon as the target is visible; straight segments run the Lyapunov
attraction controller. It replans from its current pose when it strays more than
``replan_distance`` from the planned path, or when its heading is about to take it within
``guard`` of an obstacle; if that happens again within a second of a replan, the reactive MCA
expert takes over. The map comes from ``env.unwrapped.scenario``, the
documented accessor; the pose is dead-reckoned from the observation like the expert's. On a
map where gLC* finds no plan, the reactive MCA expert drives the episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import mca_gym  # noqa: F401
from mca_gym import validation as check
from mca_gym.actions import from_command
from mca_gym.cli import run
from mca_gym.controllers import Mode
from mca_gym.controllers.attraction import AttractionConfig, lyapunov_attraction_command
from mca_gym.controllers.limit_cycle import LimitCycleConfig, limit_cycle_command, obstacle_frame
from mca_gym.controllers.supervisor import any_heading_intrusion
from mca_gym.planning.gaps import closed_gaps
from mca_gym.planning.glc import GLCConfig, Plan, glc_star
from mca_gym.planning.lc_segment import PlanningScene
from mca_gym.policies import ControllerState, ExpertPolicy, policy_inputs
from mca_gym.robot import unicycle_step
from mca_gym.scenarios import Scenario


@dataclass
class _Follow:
    plan: Plan
    scenario: Scenario
    """The map the plan was made on: ``real``, with virtual obstacles after its own if gaps are closed."""
    real: Scenario
    """The env's map."""
    pose: tuple[float, float, float]
    index: int = 0
    prev_x_prime: float = -math.inf
    mode: Mode = Mode.ATTRACTION
    lyapunov: float = 0.0
    since_replan: float = 0.0
    replans: int = 0
    planning_times: list[float] = field(default_factory=list)
    scene: PlanningScene | None = None
    fallback: Any = None
    """The reactive expert's state once it took over."""
    use_expert: bool = False
    """Set when replanning did not restore a safe course: the expert drives from then on."""
    owners: tuple[int, ...] = ()
    """For each virtual obstacle of ``scenario`` (after the real ones), the real obstacle it closes a gap beside."""

    def real_obstacle(self, j: int) -> int:
        """The real obstacle behind index ``j`` of the planned map."""
        n_real = len(self.real.obstacles)
        return j if j < n_real else self.owners[j - n_real]


@dataclass
class GLCState(ControllerState):
    """Per-episode memory, exposing the modes like the expert's state."""

    episodes: list[_Follow]

    def __len__(self) -> int:
        return len(self.episodes)

    def _controller(self, i: int) -> tuple[int, float, int]:
        e = self.episodes[i]
        if e.use_expert or not e.plan.feasible:
            return e.mode, e.lyapunov, int(e.fallback.avoided[0]) if e.fallback is not None else -1
        wp = e.plan.waypoints[e.index] if e.index < len(e.plan.waypoints) else None
        return e.mode, e.lyapunov, e.real_obstacle(wp.obstacle) if wp is not None and wp.kind == "limit-cycle" else -1


class GLCPolicy:
    """Plan with gLC* on each env's map, follow with the reactive controllers (single or vector env)."""

    def __init__(
        self,
        env: Any,
        config: GLCConfig | None = None,
        replan_distance: float = 0.5,
        guard: float = 0.1,
        lookahead: float = 0.3,
        gap_closing: float | None = None,
    ) -> None:
        """Plan with ``config`` and follow (see the module docstring).

        ``gap_closing`` [m]: plan on the map with every gap narrower than 2 (R_R + M_s) + ``gap_closing``
        between two obstacle surfaces closed (:func:`mca_gym.planning.gaps.closed_gaps`); None: the map as it is.
        """
        self.gap_closing = None if gap_closing is None else check.real(gap_closing, "gap_closing", check.NON_NEGATIVE)
        self.env = env.unwrapped
        self.config = config or GLCConfig()
        self.replan_distance = replan_distance
        self.guard = guard
        """Clearance [m] below which the heading counts as unsafe (the plan keeps M_s - 0.01)."""
        self.lookahead = lookahead
        """Distance along the heading checked for safety [m]."""
        self.attraction = AttractionConfig()
        self.avoidance = replace(LimitCycleConfig(), safety_margin=self.config.safety_margin)
        self._avoidances: dict[float, LimitCycleConfig] = {}
        self.expert = ExpertPolicy(self.env.config, layout=self.env.layout)  # drives one world at a time

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """SB3's contract, for one observation (D,) or a batch (N, D) of a vector env; plans when an episode starts.

        ``episode_start`` as SB3 passes it (True where the observation is the first of an episode).
        """
        obs, batched, starts = policy_inputs(self.env.layout, observation, episode_start)
        n = obs.shape[0]
        if n > 1 and not hasattr(self.env, "scenarios"):
            raise ValueError(f"GLCPolicy got {n} observations but its env is a single env: pass one observation")
        if state is None or len(state.episodes) != n:
            state, starts = GLCState([None] * n), np.ones(n, dtype=bool)  # type: ignore[list-item]
        actions = np.stack([self._act(state, i, obs[i], bool(starts[i])) for i in range(n)])
        return (actions if batched else actions[0]), state

    def _scenario(self, i: int) -> Scenario:
        """The map of env i: the documented ``scenario`` (single env) or ``scenarios[i]`` (vector env)."""
        return self.env.scenarios[i] if hasattr(self.env, "scenarios") else self.env.scenario

    def _act(self, state: GLCState, i: int, obs: np.ndarray, starting: bool) -> np.ndarray:
        cfg = self.env.config
        if starting:
            real = self._scenario(i)
            scenario, owners = self._planned_map(real)
            plan = glc_star(scenario, self.config)
            state.episodes[i] = _Follow(
                plan, scenario, real, scenario.start, planning_times=[plan.planning_time], owners=owners
            )
        else:
            follow = state.episodes[i]
            speeds = self.env.layout.speeds(obs)
            follow.pose = unicycle_step(follow.pose, float(speeds["v"]), float(speeds["w"]), cfg.dt)
        follow = state.episodes[i]
        if not follow.plan.feasible or follow.use_expert:  # the reactive MCA drives instead
            action, follow.fallback = self.expert.predict(obs, follow.fallback, np.array([follow.fallback is None]))
            follow.mode, follow.lyapunov = int(follow.fallback.modes[0]), float(follow.fallback.lyapunov[0])
            return action
        v, w = self._command(follow)
        return from_command(v, w, cfg.robot)

    def _planned_map(self, scenario: Scenario) -> tuple[Scenario, tuple[int, ...]]:
        """The map the plan is made on, and the real obstacle behind each virtual one (see ``gap_closing``)."""
        if self.gap_closing is None:
            return scenario, ()
        inflation = scenario.robot_radius + self.config.safety_margin
        keep = inflation - self.config.collision_tolerance
        return closed_gaps(scenario, 2.0 * inflation + self.gap_closing, keep)

    def _command(self, f: _Follow) -> tuple[float, float]:
        robot, dt = self.env.config.robot, self.env.config.dt
        f.since_replan += dt
        if self._unsafe_ahead(f):  # tracking errors are taking the robot toward an obstacle
            if f.since_replan < 1.0:
                f.use_expert = True
            else:
                self._replan(f)
        elif f.since_replan > 2.0 and _distance_to(f.plan.path, f.pose[:2]) > self.replan_distance:
            self._replan(f)
        goal = f.scenario.goal
        waypoints = f.plan.waypoints
        while f.index < len(waypoints) and waypoints[f.index].kind == "limit-cycle":
            wp = waypoints[f.index]
            ox, oy, _ = f.scenario.obstacles[wp.obstacle]
            x_prime, _ = obstacle_frame(f.pose[:2], (ox, oy), goal)
            last_arc = f.index + 1 == len(waypoints) - 1 and waypoints[-1].kind == "straight"
            crossed = f.prev_x_prime <= 0.0 < x_prime
            visible = last_arc and self._target_visible(f)
            if (crossed and not last_arc) or visible:
                f.index += 1
                f.prev_x_prime = -math.inf
                continue
            f.prev_x_prime = x_prime
            r_c = f.scenario.obstacles[wp.obstacle][2] + f.scenario.robot_radius + self.config.safety_margin
            lc = self._avoidance(wp.mu * r_c**2)
            v, w, f.lyapunov = limit_cycle_command(f.pose, (ox, oy), r_c, wp.direction, robot.v_max, robot.w_max, lc)
            f.mode = Mode.AVOID_CW if wp.direction > 0 else Mode.AVOID_CCW
            return v, w
        v, w, f.lyapunov = lyapunov_attraction_command(f.pose, goal, robot.v_max, robot.w_max, self.attraction)
        f.mode = Mode.ATTRACTION
        return v, w

    def _avoidance(self, mu_rc2: float) -> LimitCycleConfig:
        """The avoidance config with ``mu_rc2`` [m^2]; one per value (a waypoint's holds for many steps)."""
        lc = self._avoidances.get(mu_rc2)
        if lc is None:
            if len(self._avoidances) > 4096:
                self._avoidances.clear()
            lc = self._avoidances[mu_rc2] = replace(self.avoidance, mu_rc2=mu_rc2)
        return lc

    def _unsafe_ahead(self, f: _Follow) -> bool:
        """Would the next ``lookahead`` metres of heading come within ``guard`` of an obstacle?"""
        x, y, theta = f.pose
        c, s = math.cos(theta), math.sin(theta)
        rr = f.scenario.robot_radius + self.guard
        return any_heading_intrusion(x, y, c, s, f.scenario.obstacle_array, rr, self.lookahead)

    def _target_visible(self, f: _Follow) -> bool:
        if f.scene is None:
            f.scene = PlanningScene(f.scenario, self.config)
        return bool(f.scene.visible(np.array([f.pose[:2]]))[0])

    def _replan(self, f: _Follow) -> None:
        scenario, owners = self._planned_map(
            replace(f.real, start=(f.pose[0], f.pose[1], f.pose[2]))
        )  # gaps closed afresh: none beside the robot's pose
        plan = glc_star(scenario, self.config)
        f.planning_times.append(plan.planning_time)
        f.replans += 1
        f.since_replan = 0.0
        if plan.feasible:
            f.plan, f.index, f.prev_x_prime = plan, 0, -math.inf
            if owners != f.owners or scenario.obstacles != f.scenario.obstacles:
                f.scenario, f.owners, f.scene = scenario, owners, None


def _distance_to(path: np.ndarray, p: tuple[float, float]) -> float:
    if not len(path):
        return math.inf
    return float(np.min(np.hypot(path[:, 0] - p[0], path[:, 1] - p[1])))


@dataclass
class Args:
    """Draw the report's Figure 16: the gLC* path, the explored alternatives and the exact optimum."""

    scenario: str = "glc-five-obstacles"
    """Named scenario."""
    figures: Path = Path("out")
    """Output folder."""
    shortcuts: bool = True
    """Use the report's Euclidean segments."""


def main(args: Args) -> Path:
    """Plan, draw and print the comparison with the exact optimum."""
    from mca_gym.figures import draw_scenario, pyplot, save_figure
    from mca_gym.planning.shortest_path import shortest_path

    env = gym.make("MCA-LimitCycle-v0", scenario=args.scenario)
    env.reset()
    scenario = env.unwrapped.scenario
    cfg = GLCConfig(shortcuts=args.shortcuts)
    plan = glc_star(scenario, cfg)
    clearance = scenario.robot_radius + cfg.safety_margin
    exact = shortest_path(scenario.start[:2], scenario.goal, scenario.obstacle_array, clearance, scenario.bounds)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 6))
    draw_scenario(ax, scenario, LimitCycleConfig(safety_margin=cfg.safety_margin))
    for alt in plan.alternatives:
        ax.plot(alt[:, 0], alt[:, 1], color="tab:green", lw=0.6, alpha=0.35)
    ax.plot(exact.points[:, 0], exact.points[:, 1], "k--", lw=1.2, label=f"exact shortest, {exact.length:.3f} m")
    ax.plot(plan.path[:, 0], plan.path[:, 1], color="tab:green", lw=2.5, label=f"gLC*, {plan.length:.3f} m")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"{scenario.name}: gLC* / optimum = {plan.length / exact.length:.4f} (same clearance R_R + M_s)")
    path = save_figure(fig, args.figures / f"{scenario.name}_glc.png")
    print(
        f"gLC* length {plan.length:.3f} m, exact optimum {exact.length:.3f} m, ratio {plan.length / exact.length:.4f}"
    )
    print(f"nodes expanded {plan.nodes_expanded}, planning time {plan.planning_time:.3f} s")
    print(f"wrote {path}")
    return path


if __name__ == "__main__":
    run(main, Args)
