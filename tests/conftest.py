"""Headless test setup: no window, no GUI backend, no hash randomness."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import gymnasium as gym  # noqa: E402
import pytest  # noqa: E402

import mca_gym  # noqa: E402, F401

MCA_SPECS = [s for s in gym.registry.values() if str(s.entry_point).startswith("mca_gym")]


@pytest.fixture(params=MCA_SPECS, ids=[s.id for s in MCA_SPECS])
def spec(request):
    """Every env id this package registers."""
    return request.param
