"""Shared fixtures. Randomness only through explicit seeds."""

from __future__ import annotations

import numpy as np
import pytest

from armfuzzy import RobotModel


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    return RobotModel()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(autouse=True)
def _no_global_random_leak():
    """No test may change numpy's global random state behind the others' backs."""
    before = np.random.get_state()  # noqa: NPY002 - the legacy global state is what leaks
    yield
    after = np.random.get_state()  # noqa: NPY002
    assert (
        before[0] == after[0] and np.array_equal(before[1], after[1]) and before[2:] == after[2:]
    ), "test leaked a change of numpy's global random state"


@pytest.fixture
def lock_holder():
    """``with lock_holder(lock_file) as pid:`` another process holds armfuzzy's output lock at
    ``lock_file`` for the block (it has it when the block starts); its pid is given."""
    import contextlib
    import subprocess
    import sys

    @contextlib.contextmanager
    def hold(lock_file):
        holder = subprocess.Popen(
            [
                sys.executable,
                "-c",
                "import sys\n"
                "from armfuzzy.core.locks import output_lock\n"
                f"with output_lock({str(lock_file)!r}, 'x'):\n"
                "    print('held', flush=True); sys.stdin.read()\n",
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert holder.stdout.readline().strip() == "held"
            yield holder.pid
        finally:
            holder.communicate("", timeout=30)
        assert holder.returncode == 0

    return hold
