"""Headless test setup: no window, no GUI backend, no hash randomness."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import gymnasium as gym  # noqa: E402
import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

import mca_gym  # noqa: E402, F401

# Tests check behaviour, not speed: the first call of a compiled function loads or compiles its
# machine code (seconds on a fresh install), which hypothesis's per-example deadline would fail.
settings.register_profile("behaviour", deadline=None)
settings.load_profile("behaviour")

MCA_SPECS = [s for s in gym.registry.values() if str(s.entry_point).startswith("mca_gym")]


@pytest.fixture(autouse=True, scope="session")
def sb3_log_folder(tmp_path_factory):
    """SB3 makes a log folder for every model that learns without one: one folder in pytest's temp dir."""
    os.environ.setdefault("SB3_LOGDIR", str(tmp_path_factory.mktemp("sb3")))


@pytest.fixture(params=MCA_SPECS, ids=[s.id for s in MCA_SPECS])
def spec(request):
    """Every env id this package registers."""
    return request.param


def pytest_collection_modifyitems(items):
    """The install tests first: they take the longest, so under pytest-xdist (``-n``) they start at once
    and the other workers run the rest beside them. Without xdist, only the order changes."""
    items.sort(key=lambda item: item.path.name != "test_wheel.py")  # stable: the rest keep their order
