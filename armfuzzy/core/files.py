"""Output files: paths checked before any work, atomic writes, strict JSON.

Every file armfuzzy writes is checked up front (:func:`check_output_file`,
:func:`check_output_dir`), so that a long run (PSO, the reproduction) never fails at its very end
because of a typo in a path. armfuzzy writes only regular files: an existing folder, device, FIFO
or socket at an output path is refused (an atomic write renames over what is there, and would
replace a device node by a file), and a symbolic link is written through, atomically beside its
target. JSON is strict (RFC 8259): a non-finite float, such as a settling time that is never
reached (``inf``), is written as ``null``, never as ``Infinity`` or ``NaN``.
"""

from __future__ import annotations

import json
import math
import os
import secrets
import stat
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .errors import InputError, OutputError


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


def _kind(mode: int) -> str | None:
    """What a non-regular file is, in words (None for a regular file)."""
    if stat.S_ISREG(mode):
        return None
    for test, name in (
        (stat.S_ISDIR, "an existing folder"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def _target(path: str | Path, what: str = "output file") -> Path:
    """``path``, or the file a symbolic link at ``path`` points to (through every link, a
    dangling one included): where the bytes are to go."""
    p = _nonempty(path, what)
    if not p.is_symlink():
        return p
    try:
        return p.resolve(strict=False)
    except (RuntimeError, OSError):  # Python 3.11: RuntimeError on a loop; 3.13: OSError
        raise InputError(f"{what} {p} is a loop of symbolic links: point it at a file") from None


def _broken_link(p: Path) -> str | None:
    """What is wrong with a symbolic link at ``p`` that leads nowhere ("a dangling symbolic
    link", "a loop of symbolic links"), or None."""
    if not p.is_symlink() or p.exists():
        return None
    try:
        p.resolve(strict=True)
    except FileNotFoundError:
        return "a dangling symbolic link"
    except (RuntimeError, OSError):  # Python 3.11: RuntimeError on a loop; 3.13: OSError
        return "a loop of symbolic links"
    return None


def _nonempty(path: str | os.PathLike, what: str) -> Path:
    # Path("") is ".": an empty option value would silently mean the current folder.
    if isinstance(path, str) and not path.strip():
        raise InputError(f"{what} is empty: give a path")
    if not isinstance(path, str | os.PathLike):
        raise InputError(f"{what} must be a path, got {path!r}")
    return Path(path)


def check_output_file(path: str | Path, what: str = "output file") -> Path:
    """Check that ``path`` can be written as a regular file, before the work that produces it
    starts.

    Parameters
    ----------
    path : str or Path
        The file to be written. A symbolic link is followed: its target is written.
    what : str
        What the file is, for the error message (``"gains file"``, ``"--out"``).

    Returns
    -------
    Path
        The file to write: ``path``, or the target of the link at ``path``.

    Raises
    ------
    InputError
        If ``path`` (or its link's target) exists and is not a regular file (a folder, a device,
        a FIFO, a socket), its folder does not exist or is not a folder, the folder is not
        writable, or the file exists and is read-only.
    """
    given = _nonempty(path, what)
    p = _target(given, what)
    via = "" if p == given else f" (a link to {p})"
    try:
        mode = p.stat().st_mode
    except (FileNotFoundError, NotADirectoryError):
        mode = None
    except OSError as exc:
        raise InputError(f"cannot write {what} {given}{via}: {exc.strerror}") from None
    if mode is not None and (kind := _kind(mode)) is not None:
        hint = "give a file name" if stat.S_ISDIR(mode) else "armfuzzy writes only regular files"
        raise InputError(f"{what} {given}{via} is {kind}; {hint}")
    parent = p.parent
    if not parent.exists():
        raise InputError(f"cannot write {what} {given}{via}: folder {parent} does not exist")
    if not parent.is_dir():
        raise InputError(f"cannot write {what} {given}{via}: {parent} is not a folder")
    _probe(parent, what, given)
    if mode is not None and not os.access(p, os.W_OK):
        raise InputError(f"cannot write {what} {given}{via}: the file exists and is read-only")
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
        If ``path`` or one of its ancestors exists and is not a folder, or the folder (or, when
        it does not exist yet, its nearest existing ancestor) is not writable.
    """
    p = _nonempty(path, what)
    broken = _broken_link(p)
    if broken is not None:
        raise InputError(f"{what} {p} is {broken}: remove it or point it at a folder")
    existing = p
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        kind = _kind(existing.stat().st_mode) or "a file"
        where = f" is {kind}" if existing == p else f": {existing} is {kind}"
        raise InputError(f"{what} {p}{where}, not a folder")
    _probe(existing, what, p)
    return p


def check_input_file(
    path: str | os.PathLike, what: str, error: type[Exception] = InputError
) -> Path:
    """``path`` if it is a regular file to read, else ``error`` saying what it is instead (empty,
    a loop or dangling symbolic link, a folder, a FIFO or device, missing).

    Parameters
    ----------
    path : str or Path
    what : str
        What the file is, for the message (``"gains file"``).
    error : exception type
        Raised (:class:`InputError`, or :class:`URDFError` for a URDF).
    """
    try:
        p = _nonempty(path, what)
    except InputError as exc:
        raise error(str(exc)) from None
    broken = _broken_link(p)
    if broken is not None:
        raise error(f"{what} {p} is {broken}")
    if p.is_dir():
        raise error(f"{what} {p} is a folder: give the file")
    if p.exists() and not p.is_file():
        kind = _kind(p.stat().st_mode) or "not a regular file"
        raise error(f"{what} {p} is {kind}, not a regular file")
    if not p.is_file():
        raise error(f"{what} not found: {p}")
    return p


@contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` (or beside its link's target) for a writer that takes a
    file name (Parquet, a figure); on success it is renamed onto the target, so a reader, a crash
    or Ctrl-C never sees half a file and the temporary file never stays behind.

    Parameters
    ----------
    path : str or Path
        The file to (over)write; must not be an existing non-regular file
        (:func:`check_output_file`).

    Yields
    ------
    Path
        Where to write. It keeps ``path``'s suffix (writers choose a format by it).

    Raises
    ------
    OutputError
        When the file cannot be written (a full disk): names ``path``; nothing is left behind.
    """
    p = _target(path)
    if p.exists() and (kind := _kind(p.stat().st_mode)) is not None:
        raise InputError(f"output file {path} is {kind}; armfuzzy writes only regular files")
    # os.open, not mkstemp: mkstemp makes the file 0600, and a report is for everyone who can
    # read the folder (the umask decides, as for every other file written).
    tmp = p.with_name(f".{p.stem}.{os.getpid()}.{secrets.token_hex(4)}.tmp{p.suffix}")
    try:
        os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    except OSError as exc:
        raise OutputError(exc.errno, f"cannot write {path}: {exc.strerror}") from None
    try:
        if p.exists():  # an overwritten file keeps its mode, as open(p, "w") would
            os.chmod(tmp, stat.S_IMODE(p.stat().st_mode))
        yield tmp
        os.replace(tmp, p)
    except OutputError:
        tmp.unlink(missing_ok=True)
        raise
    except OSError as exc:
        # A full disk or a quota shows here, at the end of the work: name the file at least.
        tmp.unlink(missing_ok=True)
        raise OutputError(exc.errno, f"cannot write {path}: {exc.strerror or exc}") from None
    except BaseException:
        # BaseException: a KeyboardInterrupt during the write must not leave the .tmp either.
        tmp.unlink(missing_ok=True)
        raise


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_output`).

    Returns
    -------
    Path
        The file written (a link's target).
    """
    with atomic_output(path) as tmp:
        tmp.write_bytes(data)
    return _target(path)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`atomic_output`).

    Returns
    -------
    Path
        ``path`` as given (a link at it is kept and its target written).
    """
    with atomic_output(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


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
