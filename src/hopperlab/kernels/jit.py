"""The one way hopperlab's kernels are compiled: numba's ``njit`` and ``prange``, imported only
after the kernel cache's locator is installed (``kernels.cache``), so that no kernel is ever cached
where ``kernels.cache`` does not look. Every module with a kernel imports its decorator from here."""

from .cache import install

install()

from numba import njit, prange  # noqa: E402

__all__ = ["njit", "prange"]
