"""Locating and checking URDF files before Pinocchio reads them.

Pinocchio reports most defects as a generic "does not contain a valid URDF model", silently
accepts a negative mass, builds a zero-inertia body from ``mass="nan"`` and reads a missing
``izz`` as 0. :func:`check_urdf` checks what Pinocchio does not, and names the file, the link
and the offending value; :func:`check_meshes` names a visual mesh that cannot be found, with the
folders searched.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from importlib import resources
from pathlib import Path

import numpy as np

from ..core.errors import URDFError
from ..core.files import check_input_file

#: Joint types that Pinocchio maps to one actuated degree of freedom with nq == nv.
_SUPPORTED_JOINTS = {"revolute", "prismatic"}
_ALL_JOINTS = {"revolute", "continuous", "prismatic", "fixed", "floating", "planar"}
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def default_urdf_path() -> Path:
    """Path of the packaged thesis arm ``three_link.urdf`` (works from any working directory)."""
    return Path(str(resources.files("armfuzzy").joinpath("data/three_link.urdf")))


def _float(text: str | None, where: str, path: Path) -> float:
    if text is None:
        raise URDFError(f"{path}: {where} is missing")
    try:
        val = float(text)
    except ValueError:
        raise URDFError(f"{path}: {where} is not a number: {text!r}") from None
    if not math.isfinite(val):
        raise URDFError(f"{path}: {where} must be finite, got {text!r}")
    return val


def check_urdf(path: str | Path, continuous: str = "refuse") -> ET.Element:
    """Parse ``path`` and check that it describes a physical, actuated, fixed-base robot.

    Checks: the file exists and is well-formed XML with a ``<robot>`` root; every ``<mass>``
    has a value, finite and > 0 (0 is accepted only for a massless placeholder link whose
    inertia is zero too, as in many vendor URDFs); every ``<inertia>`` has all six attributes
    ``ixx ixy ixz iyy iyz izz``, finite, symmetric positive semi-definite and satisfying the
    triangle inequality (ixx + iyy >= izz and permutations) -- the conditions for a rigid body
    to exist; joint types are known and neither ``floating`` nor ``planar`` (a floating base is
    not supported); no link is the child of two joints (a closed loop is not supported); at
    least one revolute or prismatic joint.

    Parameters
    ----------
    path : path
        The URDF file.
    continuous : {"refuse", "revolute"}
        ``"refuse"``: a ``continuous`` joint is an error. ``"revolute"``: it is accepted (the
        caller builds it as an unbounded revolute joint, see :func:`urdf_xml_for_pinocchio`).

    Returns
    -------
    xml.etree.ElementTree.Element
        The parsed ``<robot>`` element.

    Raises
    ------
    armfuzzy.core.errors.URDFError
        Naming the file, the link or joint and the offending value.
    """
    if continuous not in ("refuse", "revolute"):
        raise URDFError(f"continuous must be 'refuse' or 'revolute', got {continuous!r}")
    path = Path(path)
    if path.is_dir():
        raise URDFError(f"{path} is a folder, not a URDF file: give the .urdf file in it")
    path = check_input_file(path, "URDF file", URDFError)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise URDFError(f"{path}: malformed URDF XML: {exc}") from None
    if root.tag != "robot":
        raise URDFError(f"{path}: root element must be <robot>, got <{root.tag}>")

    for link in root.findall("link"):
        name = link.get("name", "?")
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass_el = inertial.find("mass")
        if mass_el is None:
            raise URDFError(f"{path}: link {name!r} has <inertial> without <mass>")
        mass = _float(mass_el.get("value"), f"link {name!r} mass", path)
        if mass < 0:
            raise URDFError(f"{path}: link {name!r} has non-positive mass {mass} kg")
        inertia_el = inertial.find("inertia")
        if inertia_el is None:
            raise URDFError(f"{path}: link {name!r} has <inertial> without <inertia>")
        missing = [k for k in _INERTIA_KEYS if inertia_el.get(k) is None]
        if missing:
            # Pinocchio would read a missing attribute as 0 and build another body than meant.
            raise URDFError(
                f"{path}: link {name!r} <inertia> is missing attribute(s) {missing}; "
                f"all of {list(_INERTIA_KEYS)} are required (in kg m^2)"
            )
        ixx, ixy, ixz, iyy, iyz, izz = (
            _float(inertia_el.get(k), f"link {name!r} inertia {k}", path) for k in _INERTIA_KEYS
        )
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        if mass == 0 and np.any(inertia != 0):
            # A massless placeholder link (zero mass and zero inertia) is common and harmless;
            # zero mass with rotational inertia is not a rigid body.
            raise URDFError(
                f"{path}: link {name!r} has non-positive mass 0 kg but non-zero inertia"
            )
        eig = np.linalg.eigvalsh(inertia)
        tol = 1e-12 * max(1.0, float(np.abs(eig).max()))
        if eig.min() < -tol:
            raise URDFError(
                f"{path}: link {name!r} inertia is not positive semi-definite "
                f"(eigenvalues {eig.round(6).tolist()} kg m^2)"
            )
        a, b, c = eig
        if a + b < c - tol or a + c < b - tol or b + c < a - tol:
            raise URDFError(
                f"{path}: link {name!r} inertia violates the triangle inequality "
                f"(principal moments {eig.round(6).tolist()} kg m^2): no rigid body has it"
            )

    for link in root.findall("link"):
        _check_numbers(link, f"link {link.get('name', '?')!r}", path)
    link_names = [el.get("name") for el in root.findall("link")]
    if None in link_names:
        raise URDFError(f"{path}: a <link> has no name")
    for lname in link_names:
        if link_names.count(lname) > 1:
            raise URDFError(f"{path}: link {lname!r} is defined twice")
    joint_names = [el.get("name") for el in root.findall("joint")]
    for jn in joint_names:
        if jn is None:
            raise URDFError(f"{path}: a <joint> has no name")
        if joint_names.count(jn) > 1:
            raise URDFError(f"{path}: joint {jn!r} is defined twice")

    n_actuated = 0
    parent_of: dict[str, str] = {}
    child_of: dict[str, str] = {}
    for joint in root.findall("joint"):
        jtype = joint.get("type", "")
        jname = joint.get("name", "?")
        if jtype not in _ALL_JOINTS:
            raise URDFError(f"{path}: joint {jname!r} has unknown type {jtype!r}")
        # What urdfdom refuses with lines of its own on stderr and a message naming no joint.
        ends: dict[str, str] = {}
        for tag in ("parent", "child"):
            end = joint.find(tag)
            ref = end.get("link") if end is not None else None
            if ref is None:
                raise URDFError(f"{path}: joint {jname!r} has no <{tag} link=...>")
            if ref not in link_names:
                raise URDFError(f"{path}: joint {jname!r} {tag} link {ref!r} is not defined")
            ends[tag] = ref
        child_of[ends["child"]] = ends["parent"]
        for tag, keys in (("origin", ("xyz", "rpy")), ("axis", ("xyz",))):
            node = joint.find(tag)
            for key in keys:
                text = node.get(key) if node is not None else None
                if text is None:
                    continue
                parts = text.split()
                if len(parts) != 3:
                    raise URDFError(
                        f"{path}: joint {jname!r} <{tag} {key}={text!r}> needs 3 numbers"
                    )
                for x in parts:
                    _float(x, f"joint {jname!r} <{tag} {key}>", path)
        if jtype in _SUPPORTED_JOINTS:
            limit = joint.find("limit")
            if limit is None:
                raise URDFError(
                    f"{path}: {jtype} joint {jname!r} has no <limit> (the URDF format requires "
                    "effort and velocity, and lower and upper for a revolute or prismatic joint)"
                )
            for key in ("lower", "upper", "effort", "velocity"):
                text = limit.get(key)
                if text is not None:
                    _float(text, f"joint {jname!r} limit {key}", path)
        dynamics = joint.find("dynamics")
        if dynamics is not None:
            for key in ("damping", "friction"):
                text = dynamics.get(key)
                if text is not None:
                    _float(text, f"joint {jname!r} dynamics {key}", path)
        if jtype in ("floating", "planar"):
            raise URDFError(
                f"{path}: joint {jname!r} is {jtype!r}: a floating (mobile) base is not "
                "supported; armfuzzy models fixed-base arms with revolute and prismatic joints"
            )
        if jtype == "continuous" and continuous != "revolute":
            raise URDFError(
                f"{path}: joint {jname!r} is 'continuous'; armfuzzy supports revolute and "
                "prismatic joints (nq == nv). Load with continuous='revolute' to take it as an "
                "unbounded revolute joint, or give it limits as 'revolute' in the URDF."
            )
        child = joint.find("child")
        child_link = child.get("link") if child is not None else None
        if child_link is not None:
            if child_link in parent_of:
                raise URDFError(
                    f"{path}: link {child_link!r} is the child of joints "
                    f"{parent_of[child_link]!r} and {jname!r}: closed kinematic loops are not "
                    "supported (armfuzzy models open-chain, fixed-base arms)"
                )
            parent_of[child_link] = jname
        if jtype in _SUPPORTED_JOINTS or jtype == "continuous":
            n_actuated += 1
    for start in child_of:
        seen = {start}
        here = start
        while here in child_of:
            here = child_of[here]
            if here in seen:
                raise URDFError(
                    f"{path}: the joints form a cycle through link {here!r}: a URDF is a tree"
                )
            seen.add(here)
    if n_actuated == 0:
        raise URDFError(f"{path}: the URDF has no revolute or prismatic joint (zero joints)")
    return root


#: Numeric attributes of a link's elements and how many numbers each holds (urdfdom refuses any
#: other, printing its own lines, or drops the element: an inertial origin of NaN was dropped).
_NUMBERS = {"xyz": 3, "rpy": 3, "size": 3, "scale": 3, "rgba": 4, "radius": 1, "length": 1}


def _check_numbers(element: ET.Element, where: str, path: Path) -> None:
    """Every numeric attribute below ``element``: the right count of finite numbers."""
    for el in element.iter():
        for key, count in _NUMBERS.items():
            text = el.get(key)
            if text is None:
                continue
            parts = text.split()
            if len(parts) != count:
                raise URDFError(
                    f"{path}: {where} <{el.tag} {key}={text!r}> needs {count} number"
                    f"{'s' if count > 1 else ''}"
                )
            for x in parts:
                _float(x, f"{where} <{el.tag} {key}>", path)


def default_package_dirs(path: str | Path) -> list[Path]:
    """Folders searched for ``package://NAME/...`` meshes of the URDF at ``path``.

    Every folder above the URDF (the layout of example-robot-data and of ROS packages), then
    the entries of ``ROS_PACKAGE_PATH``, the variable Pinocchio reads itself.
    """
    dirs = list(Path(path).resolve().parents)
    dirs += [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    return dirs


def _resolve_mesh(filename: str, urdf_dir: Path, package_dirs: list[Path]) -> Path | None:
    # Pinocchio's rule (retrieveResourcePath): package://NAME/rest is DIR/NAME/rest for the
    # first package dir that has it; file:// and absolute paths stand alone; a relative path
    # is taken from the URDF's folder or a package dir.
    if filename.startswith("package://"):
        candidates = [d / filename[len("package://") :] for d in package_dirs]
    elif filename.startswith("file://"):
        candidates = [Path(filename[len("file://") :])]
    elif Path(filename).is_absolute():
        candidates = [Path(filename)]
    else:
        candidates = [urdf_dir / filename] + [d / filename for d in package_dirs]
    return next((c for c in candidates if c.is_file()), None)


def check_meshes(
    path: str | Path, package_dirs: Iterable[str | Path] | None = None, root=None
) -> list[Path]:
    """Check that every visual ``<mesh>`` of the URDF can be found; return their paths.

    Parameters
    ----------
    path : path
        The URDF file.
    package_dirs : iterable of path, optional
        Folders to search for ``package://`` meshes; default :func:`default_package_dirs`.
    root : xml.etree.ElementTree.Element, optional
        The already parsed ``<robot>`` element (saves a second parse).

    Returns
    -------
    list of pathlib.Path
        Resolved mesh files, in document order.

    Raises
    ------
    armfuzzy.core.errors.URDFError
        Naming the link, the mesh file name and every folder searched.
    """
    path = Path(path)
    if root is None:
        root = check_urdf(path, continuous="revolute")
    dirs = [Path(d) for d in package_dirs] if package_dirs is not None else []
    dirs += [d for d in default_package_dirs(path) if d not in dirs]
    found = []
    for link in root.findall("link"):
        for mesh in link.findall("visual/geometry/mesh"):
            filename = mesh.get("filename", "")
            resolved = _resolve_mesh(filename, path.parent, dirs)
            if resolved is None:
                raise URDFError(
                    f"{path}: link {link.get('name', '?')!r} visual mesh {filename!r} not found; "
                    f"searched {[str(d) for d in dirs]} (pass package_dirs= or set "
                    "ROS_PACKAGE_PATH)"
                )
            found.append(resolved)
    return found


def continuous_joints(root: ET.Element) -> list[str]:
    """Names of the ``continuous`` joints of a parsed URDF, in document order."""
    return [j.get("name", "?") for j in root.findall("joint") if j.get("type") == "continuous"]


def has_mimic(root: ET.Element) -> bool:
    """Whether any joint of a parsed URDF carries a ``<mimic>`` tag."""
    return root.find("joint/mimic") is not None


def urdf_xml_for_pinocchio(root: ET.Element, path: str | Path) -> str:
    """The URDF as text with every ``continuous`` joint rewritten as ``revolute``.

    Pinocchio builds a continuous joint as an unbounded revolute joint (``RUBZ``, nq = 2,
    nv = 1: q holds cos and sin), which armfuzzy's nq == nv states cannot carry. As a revolute
    joint it has one angle; its placeholder position limits here are replaced by ±inf (the
    largest double, Pinocchio's "unbounded") once the model is built. The effort and velocity
    limits of a ``<limit>`` element are kept; where there is none, 0 (= not declared).
    Relative mesh file names are made absolute, since the text has no folder of its own.
    """
    root = ET.fromstring(ET.tostring(root))
    urdf_dir = Path(path).resolve().parent
    for joint in root.findall("joint"):
        if joint.get("type") != "continuous":
            continue
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit", {"effort": "0", "velocity": "0"})
        limit.set("lower", "-1")
        limit.set("upper", "1")
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename", "")
        if filename and "://" not in filename and not Path(filename).is_absolute():
            mesh.set("filename", str(urdf_dir / filename))
    return ET.tostring(root, encoding="unicode")
