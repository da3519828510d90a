"""Closing narrow gaps: a virtual circle between two obstacles, so a plan goes round the pair.

gLC* threads any gap its safety circles leave open, R_c = r + R_R + M_s from each centre: between
two obstacles whose surfaces are at least 2 (R_R + M_s) apart. :func:`closed_gaps` lets a planner
keep out of gaps that are open but only just, by adding a circle in each gap narrower than a given
width. The MCA expert does the like with its clusters: obstacles whose safety circles overlap are
gone round as one.
"""

from __future__ import annotations

import math
from dataclasses import replace

from mca_gym.scenarios import Scenario


def closed_gaps(scenario: Scenario, width: float, keep: float) -> tuple[Scenario, tuple[int, ...]]:
    """``scenario`` with a virtual obstacle in every gap narrower than ``width`` [m] between two obstacle surfaces.

    The virtual circle lies on the segment joining the two centres and touches both surfaces (its
    radius is half the gap), so a plan that keeps ``keep`` > 0 from every surface cannot pass
    between the two: a path between them crosses that segment, and the three circles cover it.
    Overlapping or touching obstacles need no virtual circle. A virtual circle that would come
    within ``keep`` of the start or the goal is left out: the robot starts or ends in that gap.
    Virtual obstacles follow the real ones, whose indices are unchanged.

    Returns:
        The map with its virtual obstacles, and for each virtual obstacle the index of the first
        real obstacle of its pair.

    Args:
        scenario: the map.
        width: surface-to-surface gap [m] below which a gap is closed.
        keep: distance [m] a plan keeps from every surface (R_R + M_s for gLC*, less its tolerance).
    """
    if not width > 0.0 or not keep > 0.0 or not (math.isfinite(width) and math.isfinite(keep)):
        raise ValueError(f"closed_gaps needs finite width > 0 and keep > 0 [m], got width={width}, keep={keep}")
    real = scenario.obstacles
    points = (scenario.start[:2], scenario.goal)
    virtual, owners = [], []
    for a in range(len(real)):
        ax, ay, ar = real[a]
        for b in range(a + 1, len(real)):
            bx, by, br = real[b]
            distance = math.hypot(bx - ax, by - ay)
            gap = distance - ar - br
            if not 0.0 < gap < width:
                continue
            t = (ar + 0.5 * gap) / distance  # the gap's midpoint along the centre line
            circle = (ax + t * (bx - ax), ay + t * (by - ay), 0.5 * gap)
            if all(math.hypot(px - circle[0], py - circle[1]) > circle[2] + keep for px, py in points):
                virtual.append(circle)
                owners.append(a)
    return (replace(scenario, obstacles=(*real, *virtual)) if virtual else scenario), tuple(owners)
