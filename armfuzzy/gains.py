"""Gains files: JSON ``{"controller": NAME, "gains": {...}, ...}`` read by ``simulate --gains``."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .controllers import CONTROLLERS, GAIN_NAMES
from .errors import InputError


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def save_gains(path: str | Path, controller: str, gains: Mapping[str, object], **extra) -> Path:
    """Write a gains file; ``extra`` (cost, history, provenance) is stored beside the gains."""
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"cannot write gains file {path}: folder {path.parent} does not exist")
    doc = {
        "controller": controller,
        "gains": {k: _plain(v) for k, v in gains.items()},
        **{k: _plain(v) for k, v in extra.items()},
    }
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2))
    tmp.replace(path)  # atomic: a failed write never leaves half a file
    return path


def load_gains(path: str | Path, controller: str | None = None) -> dict[str, object]:
    """Read a gains file and check it is for ``controller`` (if given) with known gain names."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"gains file not found: {path}")
    try:
        doc = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"gains file {path} is not valid JSON: {exc}") from None
    if (
        not isinstance(doc, dict)
        or not isinstance(doc.get("gains"), dict)
        or "controller" not in doc
    ):
        raise InputError(f"gains file {path} must be an object with 'controller' and 'gains'")
    name = doc["controller"]
    if name not in CONTROLLERS:
        raise InputError(f"gains file {path} is for unknown controller {name!r}")
    if controller is not None and name != controller:
        raise InputError(f"gains file {path} is for controller {name!r}, not {controller!r}")
    unknown = sorted(set(doc["gains"]) - set(GAIN_NAMES[name]))
    if unknown:
        raise InputError(
            f"gains file {path}: unknown gains {unknown} for {name}; "
            f"valid: {', '.join(GAIN_NAMES[name])}"
        )
    return dict(doc["gains"])
