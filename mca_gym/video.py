"""Episodes as video: the frames of a policy's episodes, written atomically as mp4 (moviepy, ``train`` extra)."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium.wrappers import RenderCollection

from mca_gym.evaluation import Policy, run_episode


def episode_frames(env: Any, policy: Policy, seed: int | None = None, options: dict | None = None) -> list[np.ndarray]:
    """The (H, W, 3) uint8 frames of one episode (the reset frame, then one per step).

    ``env``: a single env made with ``render_mode="rgb_array"``; it is the same episode as
    :func:`mca_gym.evaluation.run_episode` gives for this seed and options.
    """
    if getattr(env, "render_mode", None) != "rgb_array":
        raise ValueError(f'episode_frames needs an env made with render_mode="rgb_array", got {env.render_mode!r}')
    collector = RenderCollection(env, pop_frames=True, reset_clean=True)
    run_episode(collector, policy, seed=seed, options=options)
    return collector.render()


def write_mp4(frames: Sequence[np.ndarray], path: str | os.PathLike[str], fps: float) -> Path:
    """Write ``frames`` as an H.264 mp4 at ``fps`` frames/s; atomic (a temporary file, then renamed).

    Raises:
        ValueError: no frames, or frames of different shapes.
    """
    from moviepy import ImageSequenceClip

    if not frames:
        raise ValueError("write_mp4 got no frames")
    if len({f.shape for f in frames}) != 1:
        raise ValueError(f"frames must all have one shape, got {sorted({f.shape for f in frames})}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.stem}.partial.mp4")  # moviepy picks the codec from the extension
    clip = ImageSequenceClip(list(frames), fps=fps)
    try:
        clip.write_videofile(str(partial), codec="libx264", audio=False, logger=None)
    finally:
        clip.close()
    os.replace(partial, path)
    return path
