"""One value per thread: the scratch buffers of an object that several threads call at once.

Kept in a dict keyed by the thread's identifier rather than in a ``threading.local``: on
CPython 3.11, a ``threading.local`` freed by the garbage collector while another thread runs
``sys._current_frames()`` deadlocks the process (the collector runs inside the interpreter's
thread-list lock, which the local's cleanup takes again). Dask's profiler calls
``sys._current_frames()`` every few milliseconds in every worker, so a worker that dropped a
stride map in a reference cycle could hang for ever.

A dead thread's value stays until the dict is full, and a new thread may be handed the value
of a dead thread whose identifier it reuses: only one live thread ever holds an identifier,
so no two threads share a value.
"""

from __future__ import annotations

import threading
from typing import Callable, Generic, TypeVar

T = TypeVar("T")
MAX_THREADS = 256  # then the values of threads that have ended are dropped


class PerThread(Generic[T]):
    """``get()`` returns this thread's value, made by ``make()`` on its first call."""

    __slots__ = ("_make", "_values")

    def __init__(self, make: Callable[[], T]):
        self._make = make
        self._values: dict[int, T] = {}

    def get(self) -> T:
        key = threading.get_ident()
        value = self._values.get(key)
        if value is None:
            if len(self._values) >= MAX_THREADS:
                alive = {t.ident for t in threading.enumerate()}
                self._values = {k: v for k, v in self._values.items() if k in alive}
            value = self._values[key] = self._make()
        return value
