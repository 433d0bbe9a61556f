"""Reading the limits an MJCF (MuJoCo XML) arm states that Pinocchio's parser leaves out.

Pinocchio's ``buildModelFromMJCF`` reads joint ranges, ``actuatorfrcrange``, ``damping`` and
``frictionloss``, but leaves the effort limit infinite for a joint driven through an
``<actuator>``. For a ``<motor>`` (or a ``<general>`` actuator with its default unit gain) the
joint torque is ``gear × ctrl``, so its limit is ``|gear| × max |ctrlrange|``; any actuator's
``forcerange`` bounds it at ``|gear| × max |forcerange|``; several actuators on one joint add.
:func:`actuator_effort_limits` reads them, resolving ``<default>`` classes as MuJoCo does (an
actuator takes its ``class``, else ``main``; a nested default inherits from its parent; the
actuator shortcuts ``motor``, ``position``, ... share one actuator default) and ``<include>``
files. MJCF states no velocity limit.

Pinocchio clamps a negative body mass to 0 and reads what it cannot parse as 0;
:func:`check_mjcf_bodies` checks the stated masses, inertias and joint friction the way
:func:`armfuzzy.robot.urdf.check_urdf` checks a URDF's.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..core.errors import URDFError
from ..core.files import check_input_file
from .urdf import check_inertia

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


def _expanded(root: ET.Element, path: Path, depth: int = 0) -> ET.Element:
    """``root`` with every ``<include file=...>`` replaced by the included file's children."""
    if depth > 20:
        raise URDFError(f"{path}: <include> nested more than 20 deep (a cycle?)")
    for parent in list(root.iter()):
        for i, child in enumerate(list(parent)):
            if child.tag != "include":
                continue
            name = child.get("file")
            if name is None:
                raise URDFError(f"{path}: an <include> has no file attribute")
            target = (path.parent / name).resolve()
            if not target.is_file():
                raise URDFError(f"{path}: <include file={name!r}>: {target} not found")
            try:
                included = _expanded(ET.parse(target).getroot(), target, depth + 1)
            except ET.ParseError as exc:
                raise URDFError(f"{target}: malformed MJCF XML: {exc}") from None
            parent.remove(child)
            for k, node in enumerate(list(included)):
                parent.insert(i + k, node)
    return root


def _actuator_tag(tag: str) -> str:
    # MuJoCo's actuator shortcuts share one default: a <general ...> default sets a <motor>'s.
    return "actuator" if tag in _ACTUATORS else tag


def _defaults(root: ET.Element) -> dict[str, dict[str, dict[str, str]]]:
    """``{class: {element tag: attributes}}`` with each nested class's parents merged in."""
    out: dict[str, dict[str, dict[str, str]]] = {}

    def walk(node: ET.Element, inherited: dict[str, dict[str, str]]) -> None:
        name = node.get("class", "main")
        merged = {tag: dict(attrs) for tag, attrs in inherited.items()}
        for child in node:
            if child.tag != "default":
                merged.setdefault(_actuator_tag(child.tag), {}).update(child.attrib)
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
    """Effort limit [N m or N] of each joint an ``<actuator>`` drives: per actuator the smaller
    of ``ctrlrange`` × ``gear`` (motors) and ``forcerange`` × ``gear``; actuators on one joint
    add.

    Joints driven by an actuator that states neither are absent (their limit is whatever
    ``actuatorfrcrange`` gives, else none).
    """
    path = Path(path)
    root = _expanded(ET.fromstring(ET.tostring(root)), path)
    defaults = _defaults(root)
    limits: dict[str, float] = {}
    unbounded: set[str] = set()
    for block in root.findall("actuator"):
        for act in block:
            if act.tag not in _ACTUATORS:
                continue
            cls = act.get("class", "main")
            if cls not in defaults and cls != "main":
                raise URDFError(
                    f"{path}: actuator {act.get('name', '?')!r} names default class {cls!r}, "
                    "which is not defined"
                )
            attrs = dict(defaults.get(cls, {}).get("actuator", {}))
            attrs.update(act.attrib)
            joint = attrs.get("joint", attrs.get("jointinparent"))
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
                limits[joint] = limits.get(joint, 0.0) + abs(gear[0]) * min(candidates)
            else:
                unbounded.add(joint)  # this actuator states no limit: the joint has none
    return {joint: limit for joint, limit in limits.items() if joint not in unbounded}


def _inertia_matrix(attrs: dict[str, str], where: str, path: Path) -> np.ndarray | None:
    if "diaginertia" in attrs:
        d = _numbers(attrs["diaginertia"], 3, f"{where} diaginertia", path)
        return None if d is None else np.diag(d[:3])
    if "fullinertia" in attrs:
        f = _numbers(attrs["fullinertia"], 6, f"{where} fullinertia", path)
        if f is None:
            return None
        xx, yy, zz, xy, xz, yz = f[:6]
        return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    return None


def check_mjcf_bodies(root: ET.Element, path: str | Path, strict: bool = False) -> None:
    """Refuse an MJCF body whose stated ``<inertial>`` is impossible (mass < 0 or not finite,
    an inertia not positive semi-definite, a principal-moment triangle inequality broken by
    more than :data:`~armfuzzy.robot.urdf.TRIANGLE_TOLERANCE`) and a joint ``damping``,
    ``frictionloss`` or ``armature`` < 0 or not finite; a smaller triangle violation is a
    warning (refused with ``strict``), as for a URDF."""
    path = Path(path)
    for body in root.iter("body"):
        name = body.get("name", "?")
        inertial = body.find("inertial")
        if inertial is not None:
            where = f"body {name!r} <inertial>"
            mass = _numbers(inertial.get("mass"), 1, f"{where} mass", path)
            if mass is not None and mass[0] < 0:
                raise URDFError(f"{path}: {where} has negative mass {mass[0]:g} kg")
            inertia = _inertia_matrix(dict(inertial.attrib), where, path)
            if inertia is not None:
                check_inertia(inertia, f"{path}: {where}", strict)
        for joint in body.findall("joint"):
            for key in ("damping", "frictionloss", "armature"):
                value = _numbers(joint.get(key), 1, f"joint {joint.get('name', '?')!r} {key}", path)
                if value is not None and value[0] < 0:
                    raise URDFError(
                        f"{path}: joint {joint.get('name', '?')!r} has {key} {value[0]:g} "
                        "(must be >= 0)"
                    )


def mjcf_meshes(root: ET.Element, path: str | Path) -> list[tuple[str, Path]]:
    """``(mesh name, file)`` of every ``<asset><mesh file=...>``, resolved as MuJoCo does
    (``compiler meshdir``, else ``assetdir``, relative to the model's folder)."""
    path = Path(path)
    compiler = root.find("compiler")
    folder = path.parent
    if compiler is not None:
        sub = compiler.get("meshdir", compiler.get("assetdir"))
        if sub is not None:
            folder = folder / sub
    out = []
    for mesh in root.iter("mesh"):
        name = mesh.get("file")
        if name is not None:
            out.append((mesh.get("name", Path(name).stem), folder / name))
    return out
