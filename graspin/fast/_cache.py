"""The compiled-code cache of graspin's numba kernels: ``_jit``, numba's ``njit`` behind a guard.

numba's ``cache=True`` fails at import ("cannot cache function ...: no locator available") when
neither the package folder nor the user's cache folder is writable, and a truncated or corrupt
cache file raises at the first call (UnpicklingError, EOFError) until it is deleted. So each
kernel gets numba's per-function cache (NUMBA_CACHE_DIR chooses its folder) behind a guard: no
cache folder means compiling in each process, a bad cache file is rebuilt with one warning, and
a failed save (full disk) costs only the next process's compile. The first compile of a process
is announced through this module's logger (the CLI shows it on stderr).
"""

from __future__ import annotations

import logging
import warnings

from numba import njit

from graspin.exceptions import GraspinWarning

logger = logging.getLogger(__name__)

try:
    from numba.core.caching import FunctionCache, NullCache
except ImportError:  # another numba layout: numba's own caching, as far as it goes
    FunctionCache = NullCache = None

_compile_announced = False
_corrupt_warned = False


def _announce_compile(cached: bool) -> None:
    """Log (once per process) that a kernel is being compiled, before it starts."""
    global _compile_announced
    if _compile_announced:
        return
    _compile_announced = True
    if cached:
        logger.info("compiling graspin's kernel, once (about 20 s); later runs load it from "
                    "the cache")
    else:
        logger.info("compiling graspin's kernel (about 20 s); no writable cache folder, so "
                    "each process compiles it again (set NUMBA_CACHE_DIR to a writable folder)")


if FunctionCache is not None:

    class _GuardedCache(FunctionCache):
        """numba's function cache that never raises: bad files are rebuilt, misses announced."""

        def load_overload(self, sig, target_context):
            try:
                result = super().load_overload(sig, target_context)
            except Exception as exc:  # noqa: BLE001 - unpickling a damaged file raises anything
                _cache_damaged(self, exc)
                result = None
            if result is None:
                _announce_compile(cached=True)
            return result

        def save_overload(self, sig, data):
            try:
                super().save_overload(sig, data)
            except Exception as exc:  # noqa: BLE001 - a full disk, a vanished folder
                logger.debug("could not save a compiled kernel to %s: %s", self.cache_path, exc)

    class _AnnouncedNullCache(NullCache):
        """No cache (no writable folder): every process compiles, and says so once."""

        def load_overload(self, sig, target_context):
            _announce_compile(cached=False)


def _cache_damaged(cache, exc: Exception) -> None:
    """Warn once that a cache file is damaged, and empty the function's index to rebuild it."""
    global _corrupt_warned
    try:
        cache.flush()  # an empty index: the compile that follows saves afresh
    except Exception as flush_exc:  # noqa: BLE001 - a read-only folder: compile each time
        logger.debug("could not reset the kernel cache in %s: %s", cache.cache_path, flush_exc)
    if not _corrupt_warned:
        _corrupt_warned = True
        warnings.warn(
            f"graspin's compiled-kernel cache in {cache.cache_path} is damaged "
            f"({type(exc).__name__}: {exc}); it is compiled again and the cache rebuilt",
            GraspinWarning,
            stacklevel=2,
        )


def _jit(func):
    """``numba.njit`` with the guarded cache (compiled without one where it cannot be had)."""
    dispatcher = njit(nogil=True, error_model="numpy")(func)
    if FunctionCache is None:
        try:
            return njit(cache=True, nogil=True, error_model="numpy")(func)
        except RuntimeError:  # no cache locator: uncached
            return dispatcher
    if not hasattr(dispatcher, "_cache"):  # NUMBA_DISABLE_JIT: plain Python
        return dispatcher
    try:
        dispatcher._cache = _GuardedCache(func)
    except RuntimeError as exc:  # "cannot cache function ...: no locator available"
        logger.debug("graspin's kernels are not cached: %s", exc)
        dispatcher._cache = _AnnouncedNullCache()
    return dispatcher
