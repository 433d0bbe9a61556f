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
