"""The one shape of a progress callback: ``progress(message, done=None, total=None)``.

Every long computation that takes ``progress`` calls it with one line saying what it is doing
(``"120 points, at k = 11.3"``); those that count their work (atlases: points) also give how
much is done of how much. A callable of one argument serves the ones that do not count."""

from __future__ import annotations

from typing import Protocol


class Progress(Protocol):
    def __call__(self, message: str, done: int | None = None,
                 total: int | None = None) -> None: ...
