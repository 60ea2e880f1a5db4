"""A lock that survives ``os.fork``: the child gets a fresh one.

A batch forks worker processes (:mod:`graspin.fast._parallel`) while other threads may be
inside a cache's critical section; the child inherits that lock held, by a thread it does not
have, and would wait on it forever. A :class:`ForkSafeLock` is replaced by a new lock in the
child, so module-level caches stay usable there.
"""

from __future__ import annotations

import os
import threading


class ForkSafeLock:
    """A ``threading.Lock`` (as a context manager) renewed in every forked child."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        if hasattr(os, "register_at_fork"):
            os.register_at_fork(after_in_child=self._renew)

    def _renew(self) -> None:
        self._lock = threading.Lock()

    def __enter__(self) -> bool:
        return self._lock.acquire()

    def __exit__(self, *exc_info: object) -> None:
        self._lock.release()
