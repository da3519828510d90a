"""gLC*: the global limit-cycle planner (limit_cycle_mca.md section 5), improved as the report asks.

The teaching code's planner, with the two improvements the report proposes (its section 4).

The planner knows the map. From a configuration it builds elementary limit-cycle segments
(spec 5.2): the robot moves at the planning speed with its heading on the limit-cycle field of
one obstacle (R_c = r + R_R + M_s, ideal tracking) until it crosses the line through the obstacle
perpendicular to the obstacle-target axis (x' from <= 0 to > 0). A segment is infeasible if the
robot enters any safety circle (R_c - 0.01 m, as the teaching code), does not reach the side of
the frame it was sent to, or ends more than 2 m from its tangent point. Segments also keep the
centre M_s inside the arena: the env ends an episode when the centre leaves it, and a plan along
the very edge leaves no room for tracking errors.

The tree (spec 5.4) expands, from each node, the straight segment to the target; the obstacles it
hits become children, both directions, each with its optimal mu (spec 5.3); obstacles hit while
trying those become children too. The cheapest root-to-target sequence is chosen (spec 5.5).

Improvements:

* **Hybrid mu search** (report section 4, item 2): a coarse log-spaced scan of mu R_c^2 over a
  broad interval, then ``refine_steps`` rounds of bisection around the best value, instead of
  the teaching code's bisection inside the fixed [4, 12], which can miss the optimum.
* **Euclidean segments** (report section 4, item 1): every node also tries the straight segment
  to the target, and while a limit-cycle segment runs, the first point from which the target
  is visible (straight line free of every safety circle) yields a leaf "limit cycle until
  visible, then straight". These leaves are added to, never substituted for, the teaching
  code's nodes, so with shortcuts a plan is never longer than without.

The search is best-first on cost + straight-line distance to the target, an admissible bound,
so the first target leaf taken is the cheapest in the tree; ``max_nodes`` bounds the worst case.
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass, field

import numpy as np

from mca_gym.controllers.limit_cycle import CLOCKWISE, COUNTER_CLOCKWISE
from mca_gym.planning.config import GLCConfig
from mca_gym.planning.lc_segment import PlanningScene, optimal_segment
from mca_gym.scenarios import Scenario


@dataclass(frozen=True)
class Waypoint:
    """One element of a plan: a limit cycle around an obstacle, or a straight segment."""

    kind: str
    """``"limit-cycle"`` or ``"straight"``."""
    obstacle: int | None
    """Index in ``scenario.obstacles`` (None for straight segments)."""
    direction: int
    """+1 clockwise, -1 counter-clockwise, 0 straight."""
    mu: float
    """mu of the limit cycle [1/(m^2 s)] (0 for straight segments)."""


@dataclass
class Plan:
    """Result of :func:`glc_star`."""

    waypoints: list[Waypoint]
    path: np.ndarray
    """(M, 2) sampled path [m] from start to target; empty if no plan was found."""
    length: float
    """Path length [m]; inf if no plan."""
    cost: float
    nodes_expanded: int
    planning_time: float
    """Wall-clock seconds."""
    alternatives: list[np.ndarray] = field(default_factory=list)
    """Every feasible segment explored, for drawing."""

    @property
    def feasible(self) -> bool:
        """Whether a plan reaches the target."""
        return math.isfinite(self.length)


@dataclass
class _Node:
    config: tuple[float, float, float]
    cost: float
    parent: int | None
    waypoint: Waypoint | None
    path: np.ndarray
    obstacles_on_branch: frozenset[int]
    is_target: bool = False


def glc_star(scenario: Scenario, config: GLCConfig | None = None) -> Plan:
    """Plan the cheapest limit-cycle path to the target of ``scenario`` (spec 5.4, 5.5)."""
    cfg = config or GLCConfig()
    started = time.perf_counter()
    scene = PlanningScene(scenario, cfg)
    target = scene.target
    start = (float(scenario.start[0]), float(scenario.start[1]), float(scenario.start[2]))
    nodes = [_Node(start, 0.0, None, None, np.array([start[:2]]), frozenset())]
    heap: list[tuple[float, int]] = [(float(np.hypot(*(target - start[:2]))), 0)]
    alternatives: list[np.ndarray] = []
    expanded = 0

    def push(node: _Node) -> None:
        nodes.append(node)
        remaining = 0.0 if node.is_target else float(np.hypot(*(target - node.config[:2])))
        heapq.heappush(heap, (node.cost + remaining, len(nodes) - 1))

    while heap and expanded < cfg.max_nodes:
        _, index = heapq.heappop(heap)
        node = nodes[index]
        if node.is_target:
            return _plan(nodes, index, expanded, time.perf_counter() - started, alternatives)
        expanded += 1
        here = np.array(node.config[:2])
        blocking = scene.hits(here, target)
        if not blocking:  # the straight segment to the target is free: nothing is shorter
            straight = Waypoint("straight", None, 0, 0.0)
            push(
                _Node(
                    node.config,
                    node.cost + float(np.hypot(*(target - here))),
                    index,
                    straight,
                    np.stack([here, target]),
                    node.obstacles_on_branch,
                    True,
                )
            )
            continue
        # the first obstacle in the way that this branch has not avoided yet (spec 5.4)
        candidates, handled = [j for j in blocking if j not in node.obstacles_on_branch][:1], set()
        while candidates:
            j = candidates.pop(0)
            if j in handled or j in node.obstacles_on_branch:
                continue
            handled.add(j)
            for s in (CLOCKWISE, COUNTER_CLOCKWISE):
                best, evaluated = optimal_segment(scene, node.config, j, s)
                for _, seg in evaluated:  # obstacles hit by any try become children too (spec 5.4)
                    candidates += [k for k in seg.hits if k not in handled]
                if cfg.shortcuts:
                    _push_visible_leaf(push, node, index, j, s, evaluated, target)
                if best is not None:
                    mu, seg = best
                    alternatives.append(seg.path)
                    waypoint = Waypoint("limit-cycle", j, s, mu)
                    push(
                        _Node(seg.end, node.cost + seg.cost, index, waypoint, seg.path, node.obstacles_on_branch | {j})
                    )
    return Plan([], np.empty((0, 2)), math.inf, math.inf, expanded, time.perf_counter() - started, alternatives)


def _push_visible_leaf(push, node: _Node, index: int, j: int, s: int, evaluated, target: np.ndarray) -> None:
    """Report's Euclidean segment: limit cycle until the target is visible, then straight."""
    best = None
    for mu, seg in evaluated:
        if seg.visible_path is None:
            continue
        part = seg.visible_path
        length = float(np.sum(np.hypot(*np.diff(part, axis=0).T))) + float(np.hypot(*(target - part[-1])))
        if best is None or length < best[0]:
            best = (length, mu, part)
    if best is None:
        return
    length, mu, part = best
    # the leaf holds the limit-cycle part; its straight completion is appended by _plan
    leaf = _Node(
        (float(part[-1, 0]), float(part[-1, 1]), 0.0),
        node.cost + length,
        index,
        Waypoint("limit-cycle", j, s, mu),
        np.concatenate([part, target[None]]),
        node.obstacles_on_branch | {j},
        True,
    )
    push(leaf)


def _plan(nodes: list[_Node], index: int, expanded: int, elapsed: float, alternatives: list[np.ndarray]) -> Plan:
    chain = []
    while index is not None:
        chain.append(nodes[index])
        index = nodes[index].parent
    chain.reverse()
    waypoints = [n.waypoint for n in chain[1:] if n.waypoint is not None]
    leaf = chain[-1]
    if leaf.waypoint is not None and leaf.waypoint.kind == "limit-cycle":
        waypoints.append(Waypoint("straight", None, 0, 0.0))  # the visible-leaf's completion
    path = np.concatenate([chain[0].path] + [n.path[1:] for n in chain[1:]])
    length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
    return Plan(waypoints, path, length, leaf.cost, expanded, elapsed, alternatives)
