"""Frozen controllers: parameters fixed at construction, changed only by building another.

A controller's parameters are validated once, in its constructor, and everything derived from them
(the fused kernel's gain block, a packed fuzzy system) may be cached; a parameter assigned
afterwards would silently disagree with that cache. So a :class:`FrozenController` refuses every
attribute assignment once its constructor has returned, its gain arrays are read-only, and
:meth:`FrozenController.with_` builds a new controller from the same constructor arguments with
some changed::

    faster = ctrl.with_(kp=30.0)      # a new controller; ctrl is unchanged

The constructor's arguments are recorded (bound by name through the signatures of the class's
``__init__`` chain) by the metaclass, after the outermost ``__init__`` has run, so a subclass's
constructor may still set its own attributes before the instance freezes.
"""

from __future__ import annotations

import copy
import inspect
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from ..core.errors import FrozenError, InputError


def readonly(arr: np.ndarray) -> np.ndarray:
    """``arr`` (a fresh array the caller owns) made read-only, returned for chaining."""
    arr.setflags(write=False)
    return arr


def _init_parameters(cls: type) -> tuple[list[str], bool]:
    """The keyword names ``cls(...)`` accepts, following ``**kwargs`` up the MRO's ``__init__``s
    (``model, reference`` first), and whether the chain ends in an open ``**kwargs``."""
    names: list[str] = []
    for klass in cls.__mro__:
        init = vars(klass).get("__init__")
        if init is None:
            continue
        if klass is object:
            return names, False
        params = list(inspect.signature(init).parameters.values())[1:]
        var_kw = False
        for p in params:
            if p.kind is p.VAR_KEYWORD:
                var_kw = True
            elif p.kind is not p.VAR_POSITIONAL and p.name not in names:
                names.append(p.name)
        if not var_kw:
            return names, False
    return names, True


class _FrozenMeta(type):
    """Records the constructor's arguments (bound to its signature) and freezes the instance after
    ``__init__``."""

    def __call__(cls, *args: Any, **kwargs: Any):
        obj = super().__call__(*args, **kwargs)
        init = vars(type(obj)).get("__init__") or type(obj).__init__
        bound = inspect.signature(init).bind(None, *args, **kwargs)  # None: self
        arguments = dict(bound.arguments)
        del arguments[next(iter(arguments))]
        # Copies of mutable numbers: the caller may reuse its array or list afterwards.
        arguments = {k: _frozen_copy(v) for k, v in arguments.items()}
        object.__setattr__(obj, "_arguments", arguments)
        object.__setattr__(obj, "_frozen", True)
        # Validated once, here: gains of one batch size (a property that raises otherwise).
        getattr(obj, "batch_size", None)
        return obj


def _frozen_copy(value: Any) -> Any:
    """A read-only copy of an array, a copy of a list or of a ``**kwargs`` dict of such values;
    anything else as it is."""
    if isinstance(value, np.ndarray):
        return readonly(value.copy())
    if isinstance(value, list):
        return copy.deepcopy(value)
    if isinstance(value, dict):
        return {k: _frozen_copy(v) for k, v in value.items()}
    return value


class FrozenController(metaclass=_FrozenMeta):
    """Base of armfuzzy's controllers: immutable after construction (see the module docstring).

    Attributes set by ``__init__`` are the controller's parameters; assigning or deleting one
    afterwards raises :class:`~armfuzzy.core.errors.FrozenError`. Caches derived from them are set
    with ``object.__setattr__`` (they depend only on immutable data).
    """

    _frozen: bool
    _arguments: dict[str, Any]

    def __setattr__(self, name: str, value: Any) -> None:
        if getattr(self, "_frozen", False):
            hint = (
                f"; build another with ctrl.with_({name}=...)"
                if name in _init_parameters(type(self))[0]
                else ""
            )
            raise FrozenError(
                f"{type(self).__name__}.{name} cannot be assigned: controllers are frozen "
                f"after construction{hint}"
            )
        object.__setattr__(self, name, value)

    def __setstate__(self, state: dict[str, Any]) -> None:
        # Unpickled arrays come back writable: make the parameters read-only again, and rebuild
        # any cache from them (a stale one would disagree with the arrays).
        for value in state.values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
        state = {**state, **({"_plan": None} if "_plan" in state else {})}
        object.__getattribute__(self, "__dict__").update(state)

    def __delattr__(self, name: str) -> None:
        if getattr(self, "_frozen", False):
            raise FrozenError(
                f"{type(self).__name__}.{name} cannot be deleted: controllers are frozen"
            )
        object.__delattr__(self, name)

    @property
    def parameters(self) -> Mapping[str, Any]:
        """The constructor arguments this controller was built with, by name (read-only; those
        passed on through ``**kwargs`` by their own names)."""
        params = inspect.signature(type(self).__init__).parameters
        flat: dict[str, Any] = {}
        for name, value in self._arguments.items():
            if params[name].kind is inspect.Parameter.VAR_KEYWORD:
                flat.update(value)
            else:
                flat[name] = value
        return MappingProxyType(flat)

    def with_(self, **changes: Any):
        """A new controller of the same class, built from this one's constructor arguments with
        ``changes`` applied (validated as any construction); this one is unchanged. An unknown
        name raises :class:`~armfuzzy.core.errors.InputError` listing the valid ones."""
        cls = type(self)
        names, open_kw = _init_parameters(cls)
        unknown = sorted(set(changes) - set(names))
        if unknown and not open_kw:
            raise InputError(
                f"{cls.__name__}.with_() got unknown parameters {unknown}; valid: "
                f"{', '.join(names)}"
            )
        sig = inspect.signature(cls.__init__)
        kinds = {p.name: p.kind for p in sig.parameters.values()}
        var_kw = next((n for n, k in kinds.items() if k is inspect.Parameter.VAR_KEYWORD), None)
        arguments = dict(self._arguments)
        for name, value in changes.items():
            kind = kinds.get(name)
            if kind is not None and kind not in (
                inspect.Parameter.VAR_POSITIONAL,
                inspect.Parameter.VAR_KEYWORD,
            ):
                arguments[name] = value
            elif var_kw is not None:
                arguments[var_kw] = {**arguments.get(var_kw, {}), name: value}
            else:  # pragma: no cover - _init_parameters refused it above
                raise InputError(f"{cls.__name__}.with_() got an unknown parameter {name!r}")
        first = next(iter(sig.parameters))  # self
        call = inspect.BoundArguments(sig, {first: None, **arguments})
        try:
            return cls(*call.args[1:], **call.kwargs)
        except TypeError as exc:  # a parameter the class sets itself (AFSMC's kf, say)
            raise InputError(f"{cls.__name__}.with_({', '.join(changes)}): {exc}") from None


__all__ = ["FrozenController", "readonly"]
