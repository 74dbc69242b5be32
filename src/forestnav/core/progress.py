"""Progress bars for long commands: shown on a terminal, silent when output is piped or with --json."""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from typing import Any, TextIO, TypeVar

T = TypeVar("T")


def wanted(json_output: bool = False, stream: TextIO | None = None) -> bool:
    """A bar only helps a person watching: on when stderr is a terminal and the output is not JSON."""
    s = sys.stderr if stream is None else stream
    return not json_output and bool(getattr(s, "isatty", lambda: False)())


class Progress:
    """A tqdm bar on stderr when `enabled`, else nothing at all; use as a context manager."""

    def __init__(self, total: float | None, desc: str, *, enabled: bool, unit: str = "it") -> None:
        self._bar: Any = None
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=False, dynamic_ncols=True)

    def update(self, n: float = 1) -> None:
        if self._bar is not None:
            self._bar.update(n)

    def set_to(self, value: float) -> None:
        """Move the bar to `value` (for progress measured in simulated seconds, not steps)."""
        if self._bar is not None:
            self._bar.update(value - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def track(items: Iterable[T], desc: str, *, enabled: bool, total: int | None = None) -> Iterator[T]:
    """Iterate `items`, with a bar when enabled."""
    with Progress(total if total is not None else _len(items), desc, enabled=enabled) as bar:
        for item in items:
            yield item
            bar.update()


def _len(items: Iterable[Any]) -> int | None:
    try:
        return len(items)  # type: ignore[arg-type]
    except TypeError:
        return None
