"""Public API documentation: every public function and method has a docstring, and a numpydoc
``Parameters`` section names every parameter of its signature (docstrings that drift from the
code are how swapped or missing parameters slip in)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re

import armfuzzy

MODULES = [
    importlib.import_module(m.name)
    for m in pkgutil.walk_packages(armfuzzy.__path__, "armfuzzy.")
    if not m.name.rsplit(".", 1)[-1].startswith("_")
]


def test_every_layer_is_covered():
    names = {module.__name__ for module in MODULES}
    for layer in ("core", "robot", "control", "sim", "studies", "report"):
        assert any(name.startswith(f"armfuzzy.{layer}.") for name in names), layer
    assert "armfuzzy.sim.engine" in names and "armfuzzy.cli" in names


def _public_callables():
    for module in MODULES:
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
                continue
            if inspect.isfunction(obj):
                yield f"{module.__name__}.{name}", obj
            elif inspect.isclass(obj):
                yield f"{module.__name__}.{name}", obj
                for mname, member in vars(obj).items():
                    if inspect.isfunction(member) and not mname.startswith("_"):
                        yield f"{module.__name__}.{name}.{mname}", member


def test_every_public_callable_has_a_docstring():
    missing = [name for name, obj in _public_callables() if not inspect.getdoc(obj)]
    # Protocol-conforming methods documented on their base class are fine.
    missing = [m for m in missing if not m.endswith((".initial_state", ".step", ".switching"))]
    assert missing == []


def test_parameters_sections_name_every_parameter():
    problems = []
    for name, obj in _public_callables():
        doc = inspect.getdoc(obj) or ""
        target = obj.__init__ if inspect.isclass(obj) else obj
        if "Parameters\n----------" not in doc:
            continue
        section = doc.split("Parameters\n----------", 1)[1]
        section = re.split(r"\n(Returns|Raises|Attributes|Notes|Examples)\n-+", section)[0]
        try:
            params = inspect.signature(target).parameters.values()
        except (TypeError, ValueError):
            continue
        for p in params:
            if p.name in ("self", "cls") or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                continue
            if not re.search(rf"(^|[\s,`]){re.escape(p.name)}([\s,:`]|$)", section):
                problems.append(f"{name}: parameter {p.name!r} not documented")
    assert problems == []


def test_ci_runs_the_readmes_test_command():
    """The README's second quick-start command installs everything its tests need (the browser
    included) and `.ci/run` executes exactly that line."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    lines = (root / "README.md").read_text().splitlines()
    command = lines[[i for i, line in enumerate(lines) if line.startswith("# 2. ")][0] + 1]
    for part in ('pip install ".[test]"', ".ci/install-browser", "pytest tests benchmarks"):
        assert part in command
    ci = (root / ".ci" / "run").read_text()
    assert "awk '/^# 2\\. /{getline; print; exit}' README.md" in ci
    assert 'bash -euo pipefail -c "$readme_test_command"' in ci


def test_readme_python_example_runs():
    """The README's "Your own arm" snippet is code that runs, not a sketch."""
    import warnings
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = text.split("## Your own arm, your own controller", 1)[1]
    code = section.split("```python", 1)[1].split("```", 1)[0]
    namespace: dict = {}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # and leaves no limit (no ArmfuzzyWarning)
        exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102
    report = namespace["report"]
    assert report["peak_tau"].shape == (6,)
    assert (report["velocity_violation"] == 0).all()


def test_the_readme_is_a_front_door_of_at_most_10_kb():
    """The README stays short: what armfuzzy is, the two commands, one example, links; the
    measured numbers live on the docs pages that own them."""
    from pathlib import Path

    readme = Path(__file__).resolve().parents[1] / "README.md"
    assert readme.stat().st_size <= 10 * 1024, readme.stat().st_size
