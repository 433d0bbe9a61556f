"""numba's ``njit``, applied lazily: ``import armfuzzy`` does not import numba (~0.25 s, with the
part of scipy it pulls in); the first call of any kernel of a module compiles (or loads from the
cache) every kernel of that module. Without numba the kernels stay plain Python.

A kernel is called through its module's attribute (``_rk4_kernel.stage_into(...)``): after the
first call that attribute is the numba dispatcher itself. A reference taken before (``from
._rk4_kernel import stage_into``) stays a :class:`_Pending`, which works but adds a Python call
(~0.15 µs) to every call.
"""

from __future__ import annotations

import functools
import importlib.util
import sys
import threading
from collections.abc import Callable
from typing import Any

HAVE_NUMBA = importlib.util.find_spec("numba") is not None
_LOCK = threading.Lock()


class _Pending:
    """A kernel whose module has not been compiled yet; calling it compiles the module."""

    def __init__(self, fn: Callable[..., Any], options: dict[str, Any]):
        functools.update_wrapper(self, fn)
        self.fn = fn
        self.options = options
        self.compiled: Callable[..., Any] | None = None

    def __call__(self, *args: Any) -> Any:
        compiled = self.compiled
        if compiled is None:
            compile_module(self.fn.__module__)
            compiled = self.compiled
            assert compiled is not None
        return compiled(*args)


def compile_module(module_name: str) -> None:
    """Replace every pending kernel of ``module_name`` by its numba dispatcher (all at once: a
    kernel that calls another needs the other compiled when numba types it; kernels of other
    modules it calls are listed in its ``_JIT_DEPENDS``)."""
    import numba

    namespace = vars(sys.modules[module_name])
    # Kernels calling another module's kernels name that module in _JIT_DEPENDS: numba must
    # find dispatchers there when it types the callers.
    for dependency in namespace.get("_JIT_DEPENDS", ()):
        compile_module(dependency)
    with _LOCK:
        for name, value in list(namespace.items()):
            if isinstance(value, _Pending) and value.compiled is None:
                value.compiled = numba.njit(**value.options)(value.fn)
                namespace[name] = value.compiled


def njit(*args: Any, **options: Any):
    """``numba.njit`` with the same arguments, compiled at the first call (see the module
    docstring); a no-op without numba."""

    def wrap(fn: Callable[..., Any]):
        return _Pending(fn, options) if HAVE_NUMBA else fn

    if args and callable(args[0]):
        return wrap(args[0])
    return wrap


__all__ = ["HAVE_NUMBA", "compile_module", "njit"]
