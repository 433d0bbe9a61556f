"""Output files: paths checked before any work, atomic writes, strict JSON.

Every file armfuzzy writes is checked up front (:func:`check_output_file`,
:func:`check_output_dir`), so that a long run (PSO, the reproduction) never fails at its very end
because of a typo in a path. JSON is strict (RFC 8259): a non-finite float, such as a settling time
that is never reached (``inf``), is written as ``null``, never as ``Infinity`` or ``NaN``.
"""

from __future__ import annotations

import json
import math
import os
import secrets
import stat
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .errors import InputError


def _probe(folder: Path, what: str, target: Path) -> None:
    """Create and remove a file in ``folder``: the one portable test that we may write there
    (``os.access`` says yes to root on a read-only mount, and no for some ACLs that allow it)."""
    try:
        fd, name = tempfile.mkstemp(prefix=".armfuzzy-probe-", dir=folder)
    except OSError as exc:
        raise InputError(
            f"cannot write {what} {target}: folder {folder} is not writable ({exc.strerror})"
        ) from None
    os.close(fd)
    os.unlink(name)


def check_output_file(path: str | Path, what: str = "output file") -> Path:
    """Check that ``path`` can be written as a file, before the work that produces it starts.

    Parameters
    ----------
    path : str or Path
        The file to be written.
    what : str
        What the file is, for the error message (``"gains file"``, ``"--out"``).

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.

    Raises
    ------
    InputError
        If ``path`` is an existing folder, its folder does not exist or is not a folder, the folder
        is not writable, or the file exists and is not writable.
    """
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{what} {p} is an existing folder; give a file name")
    parent = p.parent
    if not parent.exists():
        raise InputError(f"cannot write {what} {p}: folder {parent} does not exist")
    if not parent.is_dir():
        raise InputError(f"cannot write {what} {p}: {parent} is not a folder")
    _probe(parent, what, p)
    if p.exists() and not os.access(p, os.W_OK):
        raise InputError(f"cannot write {what} {p}: the file exists and is read-only")
    return p


def check_output_dir(path: str | Path, what: str = "output folder") -> Path:
    """Check that ``path`` is, or can be created as, a writable folder.

    Parameters
    ----------
    path : str or Path
        The folder (created later, with its parents, by the caller).
    what : str
        What the folder is, for the error message.

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.

    Raises
    ------
    InputError
        If ``path`` or one of its ancestors is an existing file, or the folder (or, when it does
        not exist yet, its nearest existing ancestor) is not writable.
    """
    p = Path(path)
    existing = p
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise InputError(f"{what} {p}: {existing} is a file, not a folder")
    _probe(existing, what, p)
    return p


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename, so a
    reader (or a crash, or Ctrl-C) never sees half a file; the temporary file never stays behind.

    Parameters
    ----------
    path : str or Path
        The file to (over)write.
    text : str
        Its content (UTF-8).

    Returns
    -------
    Path
        ``path`` as a :class:`~pathlib.Path`.
    """
    p = Path(path)
    # os.open, not mkstemp: mkstemp makes the file 0600, and a report is for everyone who can
    # read the folder (the umask decides, as for every other file written).
    tmp = p.with_name(f".{p.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        if p.exists():  # an overwritten file keeps its mode, as open(p, "w") would
            os.chmod(tmp, stat.S_IMODE(p.stat().st_mode))
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, p)
    except BaseException:
        # BaseException: a KeyboardInterrupt during the write must not leave the .tmp either.
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def finite_or_none(value: object) -> object:
    """``value`` as plain JSON data: numpy arrays and scalars to lists and numbers, tuples to
    lists, and every non-finite float (``inf``, ``nan``) to ``None``.

    Parameters
    ----------
    value : object
        Nested dicts, lists, tuples, numpy arrays, numbers, strings, bools or None.

    Returns
    -------
    object
        The same structure, made only of dict, list, str, int, float (finite), bool and None.
    """
    if isinstance(value, np.ndarray):
        return finite_or_none(value.tolist())
    if isinstance(value, np.generic):
        return finite_or_none(value.item())
    if isinstance(value, Mapping):
        return {str(k): finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_none(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def dumps(value: object, **kwargs) -> str:
    """Strict JSON text of ``value`` (see :func:`finite_or_none`); ``kwargs`` go to
    :func:`json.dumps` (``indent=2`` by default).

    Parameters
    ----------
    value : object
        The data to encode.
    **kwargs
        Further :func:`json.dumps` options.

    Returns
    -------
    str
        JSON with no ``Infinity`` or ``NaN``.
    """
    kwargs.setdefault("indent", 2)
    return json.dumps(finite_or_none(value), allow_nan=False, **kwargs)


def _refuse_constant(name: str) -> float:
    raise ValueError(f"{name} is not valid JSON (write null or a finite number)")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text} overflows a float (not a finite number)")
    return value


def loads_strict(text: str) -> object:
    """Parse JSON text, refusing the non-standard ``NaN``, ``Infinity`` and ``-Infinity`` and
    numbers too large for a float (``1e999``).

    Parameters
    ----------
    text : str
        JSON text.

    Returns
    -------
    object
        The decoded data.

    Raises
    ------
    ValueError
        On invalid JSON (:class:`json.JSONDecodeError`) or a non-finite constant.
    """
    return json.loads(text, parse_constant=_refuse_constant, parse_float=_finite_float)
