"""The gLC* planner's parameters, read by the tree (:mod:`mca_gym.planning.glc`) and its segments."""

from __future__ import annotations

from dataclasses import dataclass

from mca_gym import validation as check


@dataclass(frozen=True)
class GLCConfig:
    """Planner parameters (defaults from the teaching code where it has them)."""

    speed: float = 0.2
    """Planning speed [m/s] (teaching code)."""
    dt: float = 0.25
    """Integration step [s]: 5 cm per step at the planning speed (teaching code: 0.1 s)."""
    safety_margin: float = 0.14
    """M_s [m]: R_c = r + R_R + M_s (teaching code: Marge = R_R + 0.14)."""
    collision_tolerance: float = 0.01
    """A segment collides when it comes within R_c - tolerance of a centre [m] (teaching code)."""
    mu_rc2_range: tuple[float, float] = (0.25, 32.0)
    """Broad interval of mu R_c^2 for the coarse scan (dimensionless)."""
    coarse_samples: int = 8
    """Log-spaced mu values of the coarse scan."""
    refine_steps: int = 5
    """Bisection rounds around the best coarse value."""
    max_end_offset: float = 2.0
    """A segment ending farther than this from its tangent point is infeasible [m] (teaching code)."""
    shortcuts: bool = True
    """Add the report's Euclidean segments."""
    cost: str = "length"
    """``"length"`` (the teaching code's active cost) or ``"multi"`` (its commented multi-criteria cost)."""
    k_setpoint: float = 0.01
    """multi: weight of the end point's distance to the tangent point."""
    k_curvature: float = 0.0005
    """multi: weight of the summed squared curvature [m^2]."""
    max_nodes: int = 400
    """Node budget of the tree."""

    def __post_init__(self) -> None:
        positive = dict.fromkeys(("speed", "dt", "max_end_offset"), check.SCALE)
        weights = dict.fromkeys(
            ("safety_margin", "collision_tolerance", "k_setpoint", "k_curvature"), check.NON_NEGATIVE
        )
        counts = {"coarse_samples": check.Interval(1, 1000), "refine_steps": check.Interval(0, 100)}
        check.fields(
            self, {**positive, **weights, **counts, "mu_rc2_range": check.SCALE, "max_nodes": check.Interval(1, 10**6)}
        )
        if self.mu_rc2_range[0] > self.mu_rc2_range[1]:
            raise ValueError(f"GLCConfig.mu_rc2_range must be (lo, hi) with lo <= hi, got {self.mu_rc2_range}")
        if self.cost not in ("length", "multi"):
            raise ValueError(f"GLCConfig.cost must be 'length' or 'multi', got {self.cost!r}")
