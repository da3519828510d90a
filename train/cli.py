"""Helpers shared by the training and evaluation command lines."""

from __future__ import annotations

import json
from typing import Any


def parse_env_kwargs(text: str) -> dict[str, Any]:
    """Extra ``gym.make`` kwargs from a JSON object, e.g. ``'{"config": {"reward": {"collision": -30}}}'``.

    Raises:
        SystemExit: the text is not a JSON object; the message shows what was given.
    """
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise SystemExit(f"--env-kwargs must be a JSON object, got {text!r}: {error}") from None
    if not isinstance(value, dict):
        raise SystemExit(f'--env-kwargs must be a JSON object like \'{{"density": "dense"}}\', got {text!r}')
    return value
