"""Gains files: JSON ``{"controller": NAME, "gains": {...}, ...}`` read by ``simulate --gains``.

A gain's value is a number, a list of numbers (one per joint) or a list of equal-length lists of
numbers (one row per arm of a batch); the scalar-only gains (:data:`SCALAR_GAINS`) take a single
number, and the AFSMC ``supervisor`` takes a rule preset name (:data:`STRING_GAINS`). Files are
strict JSON: ``NaN`` and ``Infinity`` are refused when read and never written.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

from ..core.errors import InputError
from ..core.files import (
    check_input_file,
    check_output_file,
    dumps,
    finite_or_none,
    loads_strict,
    write_text_atomic,
)
from .controllers import REGISTRY

#: Gains that are one number for every joint (a list there is refused), from the registry.
SCALAR_GAINS = frozenset(
    g.name for spec in REGISTRY.values() for g in spec.gains if not g.per_joint and not g.choices
)

#: Gains given by name, with their valid names, from the registry.
STRING_GAINS: dict[str, tuple[str, ...]] = {
    g.name: g.choices for spec in REGISTRY.values() for g in spec.gains if g.choices
}

_PER_JOINT = (
    "a number, a list of numbers (one per joint) or a list of equal-length lists of numbers "
    "(one per arm of a batch)"
)


def _is_number(x: object) -> bool:
    # bool is an int to Python but `true` is no gain.
    return isinstance(x, int | float) and not isinstance(x, bool)


def _shown(value: object) -> str:
    text = json.dumps(finite_or_none(value)) if not isinstance(value, str) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_gain(where: str, name: str, value: object) -> None:
    """Raise :class:`InputError` unless ``value`` has the type gain ``name`` takes."""
    string_gains = {
        g.name: g.choices for spec in REGISTRY.values() for g in spec.gains if g.choices
    }
    scalar_gains = {
        g.name for spec in REGISTRY.values() for g in spec.gains if not g.per_joint
    } - set(string_gains)
    if name in string_gains:
        valid = string_gains[name]
        if not isinstance(value, str) or value not in valid:
            raise InputError(
                f"{where}: gain {name!r} must be one of the preset names {', '.join(valid)}; "
                f"got {_shown(value)}"
            )
        return
    if _is_number(value):
        return
    if isinstance(value, list) and value and name not in scalar_gains:
        if all(_is_number(x) for x in value):
            return
        rows_ok = all(
            isinstance(row, list) and row and all(_is_number(x) for x in row) for row in value
        )
        if rows_ok and len({len(row) for row in value}) == 1:
            return
    expected = "a single number" if name in scalar_gains else _PER_JOINT
    raise InputError(f"{where}: gain {name!r} must be {expected}; got {_shown(value)}")


def check_gains(gains: Mapping[str, object], controller: str, where: str = "gains") -> None:
    """Check the names and value types of ``gains`` for ``controller``.

    Parameters
    ----------
    gains : mapping of str to object
        Gain name to value (plain JSON types: numbers, lists, strings).
    controller : str
        One of :data:`~armfuzzy.control.controllers.CONTROLLERS`.
    where : str
        Where the gains come from, for the error message (a file name).

    Raises
    ------
    InputError
        Naming the gain, if a name is unknown or a value has the wrong type (see the module
        docstring); shapes and ranges are checked when the controller is built.
    """
    unknown = sorted(set(gains) - set(REGISTRY[controller].gain_names))
    if unknown:
        raise InputError(
            f"{where}: unknown gains {unknown} for {controller}; "
            f"valid: {', '.join(REGISTRY[controller].gain_names)}"
        )
    for name, value in gains.items():
        _check_gain(where, name, value)


def save_gains(path: str | Path, controller: str, gains: Mapping[str, object], **extra) -> Path:
    """Write a gains file atomically (strict JSON, non-finite extras as ``null``).

    Parameters
    ----------
    path : str or Path
        File to write; its folder must exist.
    controller : str
        The controller the gains are for (stored in the file).
    gains : mapping of str to object
        Gain values: numbers, numpy arrays or lists of them, preset names.
    **extra
        Stored beside the gains (cost, history, provenance).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InputError
        If ``path`` cannot be written or a gain has the wrong type or is not finite.
    """
    if controller not in REGISTRY:
        raise InputError(f"unknown controller {controller!r}; valid: {', '.join(REGISTRY)}")
    path = check_output_file(path, "gains file")
    plain = {k: finite_or_none(v) for k, v in gains.items()}
    check_gains(plain, controller, f"gains for {path}")
    doc = {"controller": controller, "gains": plain, **extra}
    return write_text_atomic(path, dumps(doc) + "\n")


def read_gains(path: str | Path) -> tuple[str, dict[str, object]]:
    """Read a gains file: ``(controller it names, gains)``, with names and types checked.

    Parameters
    ----------
    path : str or Path
        A gains file (as written by :func:`save_gains` or ``armfuzzy tune``).

    Returns
    -------
    controller : str
    gains : dict of str to object

    Raises
    ------
    InputError
        Naming the file (and the gain): missing file, invalid or non-strict JSON, wrong layout,
        unknown controller or gain, a value of the wrong type, or a failed tuning's file.
    """
    path = check_input_file(path, "gains file")
    try:
        doc = loads_strict(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise InputError(f"gains file {path} is not valid JSON: {exc}") from None
    if (
        not isinstance(doc, dict)
        or not isinstance(doc.get("gains"), dict)
        or "controller" not in doc
    ):
        raise InputError(f"gains file {path} must be an object with 'controller' and 'gains'")
    name = doc["controller"]
    if not isinstance(name, str) or name not in REGISTRY:
        raise InputError(
            f"gains file {path} is for unknown controller {_shown(name)}; "
            f"valid: {', '.join(REGISTRY)}"
        )
    if doc.get("failed") is True:
        raise InputError(
            f"gains file {path} records a failed tuning (every particle diverged or did no "
            "better than the penalty): its gains are not a result to run; tune again"
        )
    check_gains(doc["gains"], name, f"gains file {path}")
    return name, dict(doc["gains"])


def load_gains(path: str | Path, controller: str | None = None) -> dict[str, object]:
    """Read a gains file and check it is for ``controller`` (if given).

    Parameters
    ----------
    path : str or Path
        A gains file.
    controller : str, optional
        The controller the file must name.

    Returns
    -------
    dict of str to object
        The gains, to pass to :func:`~armfuzzy.control.controllers.make_controller`.

    Raises
    ------
    InputError
        As :func:`read_gains`, or if the file is for another controller.
    """
    name, gains = read_gains(path)
    if controller is not None and name != controller:
        raise InputError(f"gains file {path} is for controller {name!r}, not {controller!r}")
    return gains
