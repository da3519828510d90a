"""Helpers shared by the training and evaluation command lines."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import gymnasium as gym


def json_object(text: str, flag: str) -> dict[str, Any]:
    """The JSON object given to ``flag`` as text.

    Raises:
        ValueError: the text is not a JSON object; the message shows what was given.
    """
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"{flag} must be a JSON object, got {text!r}: {error}") from None
    if not isinstance(value, dict):
        raise ValueError(f"{flag} must be a JSON object, got {text!r}")
    return value


def parse_env_kwargs(text: str, flag: str = "--env-kwargs") -> dict[str, Any]:
    """Extra ``gym.make`` kwargs from a JSON object, e.g. ``'{"config": {"reward": {"collision": -30}}}'``.

    Raises:
        SystemExit: the text is not a JSON object (:func:`json_object`'s message).
    """
    try:
        return json_object(text, flag)
    except ValueError as error:
        raise SystemExit(str(error)) from None


def checked_env(
    env_id: str, env_kwargs: str, flag: str = "--env-kwargs", make: Callable[..., Any] = gym.make, **kwargs: Any
) -> Any:
    """``make(env_id, **kwargs, **env_kwargs)`` (``gym.make`` or ``gym.make_vec``), ``env_kwargs`` a JSON object.

    Raises:
        SystemExit: an id gymnasium does not know, or options the env refuses (``mca_gym.validation``),
            named with the flag that gave them, before anything else is built.
    """
    try:
        return make(env_id, **kwargs, **parse_env_kwargs(env_kwargs, flag))
    except (ValueError, TypeError, gym.error.Error) as err:
        raise SystemExit(f"--env-id {env_id} with {flag} {env_kwargs}: {err}") from None
