"""numba's ``njit`` when numba is installed, else a no-op decorator (pure-Python fallback)."""

from __future__ import annotations

try:
    import numba

    njit = numba.njit
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - numba is a dependency; keep the package importable
    HAVE_NUMBA = False

    def _no_jit(*args, **kwargs):
        if args and callable(args[0]):
            return args[0]

        def wrap(fn):
            return fn

        return wrap

    njit = _no_jit


__all__ = ["HAVE_NUMBA", "njit"]
