"""One writer per output: a lock beside a study's file or inside a campaign's folder.

The lock is :class:`filelock.FileLock` (an ``flock`` on Unix, released by the kernel when the
process dies, so a killed run never leaves a stale lock). Its file is removed while the lock is
still held, then released: a process that opened the old file meanwhile finds it unlinked once it
gets the lock (filelock checks), so two processes never hold two inodes of one path, and an output
folder is left as it was found. Who holds the lock is written to a second file,
``<lock>.holder``, so that a refused writer can be told which process to wait for.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import InputError


def _holder_text() -> str:
    since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime())
    command = " ".join(os.path.basename(a) if i == 0 else a for i, a in enumerate(sys.argv))
    return f"pid {os.getpid()} on {socket.gethostname()} since {since} ({command})"


#: The lock file of an output folder (a campaign's, a reproduction's, a verification's).
FOLDER_LOCK = ".armfuzzy.lock"


def lock_beside(path: str | Path) -> Path:
    """The lock file of an output file ``path``: ``.NAME.lock`` beside it (one name for every
    writer of that file: a study's table, a tuning checkpoint)."""
    p = Path(path)
    return p.with_name(f".{p.name}.lock")


@contextmanager
def output_lock(lock_file: str | Path, what: str) -> Iterator[Path]:
    """Hold the lock at ``lock_file`` for the ``with`` block, or refuse at once.

    Parameters
    ----------
    lock_file : str or Path
        The lock's file (its folder must exist).
    what : str
        What is locked, for the message (``"--out results.parquet"``).

    Yields
    ------
    Path
        ``lock_file``.

    Raises
    ------
    InputError
        If another process holds the lock: names the holder (pid, host, start, command).
    """
    import filelock

    path = Path(lock_file)
    holder = path.with_name(path.name + ".holder")
    lock = filelock.FileLock(path, timeout=0)
    try:
        lock.acquire()
    except filelock.Timeout:
        try:
            who = holder.read_text(encoding="utf-8").strip() or "another process"
        except OSError:
            who = "another process"
        raise InputError(
            f"{what} is being written by {who}; wait for it to finish (or stop it) and run again"
        ) from None
    try:
        holder.write_text(_holder_text() + "\n", encoding="utf-8")
        yield path
    finally:
        holder.unlink(missing_ok=True)
        path.unlink(missing_ok=True)  # before the release: see the module docstring
        lock.release()
