"""Output files: strict JSON, atomic writes, path checks."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from armfuzzy import InputError
from armfuzzy.core.files import (
    check_output_dir,
    check_output_file,
    dumps,
    finite_or_none,
    loads_strict,
    write_text_atomic,
)


def test_dumps_writes_null_for_every_non_finite_float():
    data = {
        "settling_time": math.inf,
        "nested": [1.0, -math.inf, {"x": math.nan}],
        "array": np.array([[1.0, np.inf], [np.nan, 2.0]]),
        "scalar": np.float64(np.inf),
        "int": np.int64(3),
        "tuple": (np.float32(0.5), None, True, "s"),
    }
    text = dumps(data)
    assert "Infinity" not in text and "NaN" not in text
    assert loads_strict(text) == {
        "settling_time": None,
        "nested": [1.0, None, {"x": None}],
        "array": [[1.0, None], [None, 2.0]],
        "scalar": None,
        "int": 3,
        "tuple": [0.5, None, True, "s"],
    }
    assert finite_or_none(-0.0) == 0.0 and finite_or_none(False) is False


@pytest.mark.parametrize("text", ["NaN", "[Infinity]", '{"a": -Infinity}', "1e999", "[-1e400]"])
def test_loads_strict_refuses_what_python_json_accepts(text):
    json.loads(text)  # the standard library takes it...
    with pytest.raises(ValueError):
        loads_strict(text)  # ...strict JSON does not


def test_atomic_write_leaves_no_tmp_on_failure(tmp_path):
    target = tmp_path / "f.json"
    target.write_text("old")
    with pytest.raises(UnicodeEncodeError):
        write_text_atomic(target, "\ud800")  # a lone surrogate cannot be encoded in UTF-8
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.json"]
    write_text_atomic(target, "new")
    assert target.read_text() == "new" and [p.name for p in tmp_path.iterdir()] == ["f.json"]


def test_check_output_file_and_dir(tmp_path):
    a_file = tmp_path / "a.txt"
    a_file.write_text("x")
    assert check_output_file(tmp_path / "new.json") == tmp_path / "new.json"
    assert check_output_file(a_file) == a_file  # overwriting a file is fine
    with pytest.raises(InputError, match="existing folder"):
        check_output_file(tmp_path, "--out")
    with pytest.raises(InputError, match="does not exist"):
        check_output_file(tmp_path / "no" / "f.json")
    with pytest.raises(InputError, match="not a folder"):
        check_output_file(a_file / "f.json")
    assert check_output_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists()  # checked, not created
    with pytest.raises(InputError, match="is a file"):
        check_output_dir(a_file / "sub" / "deeper")
    with pytest.raises(InputError, match="is a file"):
        check_output_dir(a_file)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"]  # no probe file left


def test_atomic_writes_honour_the_umask(tmp_path):
    """A report file gets the permissions of any other file written (0666 less the umask), not
    mkstemp's 0600: others who can read the folder can read it."""
    import os
    import stat

    from armfuzzy.core.files import write_text_atomic

    old = os.umask(0o022)
    try:
        path = write_text_atomic(tmp_path / "summary.json", "{}")
        plain = tmp_path / "plain.txt"
        plain.write_text("x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode) == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plain.txt", "summary.json"]
    path.chmod(0o600)  # an overwrite keeps the mode the file has
    write_text_atomic(path, "{}")
    assert stat.S_IMODE(path.stat().st_mode) == 0o600


def test_a_link_at_an_output_path_is_written_through(tmp_path):
    """A symbolic link is kept and its target (re)written atomically, beside the target."""
    from armfuzzy.core.files import atomic_output, write_bytes_atomic, write_text_atomic

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    target = elsewhere / "real.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    assert check_output_file(link) == target
    write_text_atomic(link, "new")
    assert link.is_symlink() and link.resolve() == target and target.read_text() == "new"
    write_bytes_atomic(link, b"bytes")
    assert link.is_symlink() and target.read_bytes() == b"bytes"
    with atomic_output(link) as tmp:
        assert tmp.parent == elsewhere and tmp.suffix == ".json"  # beside the target
        tmp.write_text("via a writer")
    assert link.is_symlink() and target.read_text() == "via a writer"
    assert sorted(p.name for p in elsewhere.iterdir()) == ["real.json"]  # no .tmp left
    dangling = tmp_path / "dangling.json"
    dangling.symlink_to(elsewhere / "not-yet.json")
    write_text_atomic(dangling, "created")
    assert dangling.is_symlink() and (elsewhere / "not-yet.json").read_text() == "created"


@pytest.mark.parametrize("kind", ["fifo", "socket", "device", "folder", "link-to-fifo"])
def test_only_regular_files_are_written(tmp_path, kind):
    """A device, FIFO, socket or folder at an output path is refused, and left as it was."""
    import os
    import socket
    import stat

    from armfuzzy.core.files import atomic_output, write_text_atomic

    path = tmp_path / "out"
    if kind in ("fifo", "link-to-fifo"):
        os.mkfifo(tmp_path / "fifo")
        path = tmp_path / "fifo"
        if kind == "link-to-fifo":
            path = tmp_path / "link"
            path.symlink_to(tmp_path / "fifo")
    elif kind == "socket":
        server = socket.socket(socket.AF_UNIX)
        server.bind(str(path))
        server.close()
    elif kind == "device":
        path = type(tmp_path)("/dev/null")
    else:
        path.mkdir()
    mode = os.stat(path).st_mode
    words = {"fifo": "FIFO", "link-to-fifo": "link to", "socket": "socket"}
    words |= {"device": "character device", "folder": "existing folder"}
    with pytest.raises(InputError, match=words[kind]):
        check_output_file(path)
    with pytest.raises(InputError, match="regular files|folder"):
        write_text_atomic(path, "x")
    with pytest.raises(InputError):
        with atomic_output(path):
            pass
    assert os.stat(path).st_mode == mode and stat.S_IFMT(mode) != stat.S_IFREG
    if kind != "device":
        assert {p.name for p in tmp_path.iterdir()} <= {"fifo", "link", "out"}
