"""pygame rendering: ``rgb_array`` frames and a ``human`` window. pygame is imported lazily.

Draws the arena and its border, obstacles with their limit-cycle circle (R_c = r + R_R + M_s,
dashed) and influence circle (R_I = R_c + xi, faint), the start (a square) and the goal, the
lidar beams of the last observation (``RenderConfig.lidar``), the trajectory so far and the
robot coloured by the active controller mode, and a caption: step, mode and outcome.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from mca_gym.config import RenderConfig
from mca_gym.controllers.limit_cycle import circle_radii
from mca_gym.controllers.mode import Mode
from mca_gym.scenarios import Scenario

_MODE_COLOURS = {-1: (60, 60, 60), 0: (30, 120, 220), 1: (220, 90, 30), 2: (40, 160, 70)}
_BACKGROUND = (250, 250, 247)


def _import_pygame() -> Any:
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError as err:  # pragma: no cover - pygame is a runtime dependency
        raise ImportError("rendering needs pygame: pip install pygame") from err
    return pygame


class Renderer:
    """Draws scenes; one per env, created on the first ``render()``."""

    def __init__(self, cfg: RenderConfig, mode: str, fps: int) -> None:
        self.cfg, self.mode, self.fps = cfg, mode, fps
        self.pygame = _import_pygame()
        self._window = None
        self._clock = None
        self._font = None

    def draw(
        self,
        scenario: Scenario,
        trajectory: list[tuple[float, float]],
        pose: tuple[float, float, float],
        mode: int,
        lidar: np.ndarray | None = None,
        beam_angles: np.ndarray | None = None,
        step: int = 0,
        outcome: str = "",
    ) -> np.ndarray | None:
        """Render one frame: an (H, W, 3) uint8 array in ``rgb_array`` mode, None in ``human``.

        ``lidar``: ranges [m] of the last observation along ``beam_angles`` [rad, robot frame];
        ``step``: control steps so far; ``outcome``: how the episode ended ("" while it runs).
        """
        pg = self.pygame
        size = self.cfg.size
        x0, y0, x1, y1 = scenario.bounds
        scale = size / max(x1 - x0, y1 - y0)
        width, height = int(round((x1 - x0) * scale)), int(round((y1 - y0) * scale))

        def px(x: float, y: float) -> tuple[int, int]:
            return int(round((x - x0) * scale)), int(round(height - (y - y0) * scale))  # y up

        surface = pg.Surface((width, height))
        surface.fill(_BACKGROUND)
        rr = scenario.robot_radius
        margins = self.cfg.margins
        for ox, oy, r in scenario.obstacles:
            centre = px(ox, oy)
            r_c, r_i = circle_radii(r, rr, margins)
            pg.draw.circle(surface, (225, 225, 235), centre, max(1, int(round(r_i * scale))), 1)
            _dashed_circle(pg, surface, (150, 150, 190), centre, r_c * scale)
            pg.draw.circle(surface, (90, 90, 100), centre, max(1, int(round(r * scale))))
        gx, gy = scenario.goal
        pg.draw.circle(surface, (20, 170, 60), px(gx, gy), max(2, int(round(0.2 * scale))), 2)
        sx, sy = px(*scenario.start[:2])
        half = max(3, int(round(0.6 * rr * scale)))
        pg.draw.rect(surface, (120, 120, 120), (sx - half, sy - half, 2 * half, 2 * half), 2)
        pg.draw.rect(surface, (40, 40, 40), (0, 0, width, height), 2)  # the arena border
        x, y, theta = pose
        if self.cfg.lidar and lidar is not None and beam_angles is not None:
            for r, a in zip(lidar, beam_angles, strict=True):
                end = (x + r * math.cos(theta + a), y + r * math.sin(theta + a))
                pg.draw.line(surface, (235, 200, 120), px(x, y), px(*end), 1)
        if len(trajectory) > 1:
            pg.draw.lines(surface, (200, 60, 60), False, [px(*p) for p in trajectory], 2)
        colour = _MODE_COLOURS.get(mode, _MODE_COLOURS[-1])
        pg.draw.circle(surface, colour, px(x, y), max(2, int(round(rr * scale))))
        tip = (x + 1.5 * rr * math.cos(theta), y + 1.5 * rr * math.sin(theta))
        pg.draw.line(surface, (0, 0, 0), px(x, y), px(*tip), 2)
        caption = f"step {step}   mode: {Mode(mode).label}" + (f"   {outcome}" if outcome else "")
        self._label(surface, caption, colour)

        if self.mode == "human":
            if self._window is None:
                pg.display.init()
                self._window = pg.display.set_mode((width, height))
                self._clock = pg.time.Clock()
            self._window.blit(surface, (0, 0))
            pg.event.pump()
            pg.display.flip()
            self._clock.tick(self.fps)
            return None
        return np.ascontiguousarray(np.transpose(pg.surfarray.array3d(surface), (1, 0, 2)), dtype=np.uint8)

    def _label(self, surface: Any, text: str, colour: tuple[int, int, int]) -> None:
        pg = self.pygame
        if self._font is None:
            pg.font.init()
            self._font = pg.font.Font(None, 20)
        surface.blit(self._font.render(text, True, colour), (6, 6))

    def close(self) -> None:
        """Close the window, if any."""
        if self._window is not None:
            self.pygame.display.quit()
            self._window = None


def _dashed_circle(pg: Any, surface: Any, colour: tuple[int, int, int], centre: tuple[int, int], radius: float) -> None:
    n = max(12, int(radius / 3))
    for k in range(0, n, 2):
        a0, a1 = 2 * math.pi * k / n, 2 * math.pi * (k + 1) / n
        p0 = (centre[0] + radius * math.cos(a0), centre[1] - radius * math.sin(a0))
        p1 = (centre[0] + radius * math.cos(a1), centre[1] - radius * math.sin(a1))
        pg.draw.line(surface, colour, p0, p1, 1)
