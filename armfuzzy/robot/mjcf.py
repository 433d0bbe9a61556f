"""Reading the limits an MJCF (MuJoCo XML) arm states that Pinocchio's parser leaves out.

Pinocchio's ``buildModelFromMJCF`` reads joint ranges, ``actuatorfrcrange``, ``damping`` and
``frictionloss``, but leaves the effort limit infinite for a joint driven through an
``<actuator>``. For a ``<motor>`` (or a ``<general>`` actuator with its default unit gain) the
joint torque is ``gear × ctrl``, so its limit is ``|gear| × max |ctrlrange|``; any actuator's
``forcerange`` bounds it at ``|gear| × max |forcerange|``. :func:`actuator_effort_limits` reads
both, resolving ``<default>`` classes as MuJoCo does (an actuator takes its ``class``, else
``main``; a nested default inherits from its parent). MJCF states no velocity limit.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

from ..core.errors import URDFError
from ..core.files import check_input_file

#: Actuator elements whose force is ``gain × ctrl`` with unit gain unless ``gainprm`` says other.
_CTRL_IS_FORCE = {"motor", "general"}
_ACTUATORS = {
    "motor",
    "general",
    "position",
    "velocity",
    "intvelocity",
    "damper",
    "cylinder",
    "muscle",
}


def is_mjcf(path: str | Path) -> bool:
    """Whether ``path`` names an MJCF file: its root element is ``<mujoco>``."""
    path = Path(path)
    if path.suffix.lower() == ".urdf" or not path.is_file():
        return False
    try:
        for _, element in ET.iterparse(path, events=("start",)):
            return element.tag == "mujoco"
    except ET.ParseError:
        return False
    return False


def parse_mjcf(path: str | Path) -> ET.Element:
    """Parse an MJCF file; :class:`URDFError` naming the file when it is not one."""
    path = check_input_file(Path(path), "MJCF file", URDFError)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise URDFError(f"{path}: malformed MJCF XML: {exc}") from None
    if root.tag != "mujoco":
        raise URDFError(f"{path}: root element must be <mujoco>, got <{root.tag}>")
    return root


def _defaults(root: ET.Element) -> dict[str, dict[str, dict[str, str]]]:
    """``{class: {element tag: attributes}}`` with each nested class's parents merged in."""
    out: dict[str, dict[str, dict[str, str]]] = {}

    def walk(node: ET.Element, inherited: dict[str, dict[str, str]]) -> None:
        name = node.get("class", "main")
        merged = {tag: dict(attrs) for tag, attrs in inherited.items()}
        for child in node:
            if child.tag != "default":
                merged.setdefault(child.tag, {}).update(child.attrib)
        out[name] = merged
        for child in node:
            if child.tag == "default":
                walk(child, merged)

    for top in root.findall("default"):
        walk(top, {})
    return out


def _numbers(text: str | None, count: int, where: str, path: Path) -> list[float] | None:
    if text is None:
        return None
    parts = text.split()
    try:
        values = [float(x) for x in parts]
    except ValueError:
        raise URDFError(f"{path}: {where} is not numbers: {text!r}") from None
    if len(values) < count or not all(math.isfinite(v) for v in values):
        raise URDFError(f"{path}: {where} needs {count} finite numbers, got {text!r}")
    return values


def actuator_effort_limits(root: ET.Element, path: str | Path) -> dict[str, float]:
    """Effort limit [N m or N] of each joint an ``<actuator>`` drives, from ``ctrlrange`` ×
    ``gear`` (motors) and ``forcerange`` × ``gear``; the smallest where several apply.

    Joints driven by actuators that state neither are absent (their limit is whatever
    ``actuatorfrcrange`` gives, else none).
    """
    path = Path(path)
    defaults = _defaults(root)
    limits: dict[str, float] = {}
    for block in root.findall("actuator"):
        for act in block:
            if act.tag not in _ACTUATORS:
                continue
            attrs = dict(defaults.get(act.get("class", "main"), {}).get(act.tag, {}))
            attrs.update(act.attrib)
            joint = attrs.get("joint")
            if joint is None:
                continue  # a tendon, site or body transmission: no one joint's limit
            where = f"actuator {attrs.get('name', joint)!r}"
            gear = _numbers(attrs.get("gear"), 1, f"{where} gear", path) or [1.0]
            candidates = []
            ctrl = _numbers(attrs.get("ctrlrange"), 2, f"{where} ctrlrange", path)
            gain = _numbers(attrs.get("gainprm"), 1, f"{where} gainprm", path)
            unit_gain = act.tag == "motor" or gain is None or gain[0] == 1.0
            if (
                ctrl is not None
                and attrs.get("ctrllimited", "auto") != "false"
                and act.tag in _CTRL_IS_FORCE
                and unit_gain
            ):
                candidates.append(max(abs(ctrl[0]), abs(ctrl[1])))
            force = _numbers(attrs.get("forcerange"), 2, f"{where} forcerange", path)
            if force is not None and attrs.get("forcelimited", "auto") != "false":
                candidates.append(max(abs(force[0]), abs(force[1])))
            if candidates:
                value = abs(gear[0]) * min(candidates)
                limits[joint] = min(value, limits.get(joint, math.inf))
    return limits
