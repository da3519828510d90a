"""Running a command line: parsed by tyro (the ``train`` extra), refused input ends with its message.

The library raises ``ValueError`` (or ``FileNotFoundError``) naming what is wrong before it changes
anything; on the command line that message is the whole answer, without a traceback.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any


@contextmanager
def refusals_as_messages() -> Iterator[None]:
    """A ``ValueError`` or ``FileNotFoundError`` raised inside ends the command with ``error: <message>``."""
    try:
        yield
    except (ValueError, FileNotFoundError) as err:
        raise SystemExit(f"error: {err}") from None


def run(main: Callable[[Any], Any], args_type: type, default: Any = None) -> None:
    """Parse the command line into ``args_type`` (flags over ``default``) and run ``main`` on it."""
    import tyro

    args = tyro.cli(args_type, default=default)
    with refusals_as_messages():
        main(args)
