"""Locating and checking URDF files before Pinocchio reads them.

Pinocchio reports most defects as a generic "does not contain a valid URDF model", silently
accepts a negative mass, builds a zero-inertia body from ``mass="nan"`` and reads a missing
``izz`` as 0. :func:`check_urdf` checks what Pinocchio does not, and names the file, the link
and the offending value; :func:`check_meshes` names a visual mesh that cannot be found, with the
folders searched.

Impossible physics is always refused. What common vendor files carry but the dynamics can
live with loads with one :class:`~armfuzzy.core.errors.ArmfuzzyWarning` per finding (link,
value, consequence), and is refused with ``strict=True``:

- zero mass with non-zero inertia on the fixed base (it never moves: no effect) or on a link
  fixed to another (its inertia is added to that link's body);
- a principal-moment triangle inequality (A + B >= C) broken by at most
  :data:`TRIANGLE_TOLERANCE` of the largest moment (see there);
- a visual mesh that cannot be found (the dynamics do not need it; animations draw the rest).
"""

from __future__ import annotations

import math
import os
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from importlib import resources
from pathlib import Path

import numpy as np

from ..core.errors import ArmfuzzyWarning, URDFError
from ..core.files import check_input_file

#: Joint types that Pinocchio maps to one actuated degree of freedom with nq == nv.
_SUPPORTED_JOINTS = {"revolute", "prismatic"}
_ALL_JOINTS = {"revolute", "continuous", "prismatic", "fixed", "floating", "planar"}
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")

#: Largest triangle-inequality violation, ``(C - A - B) / C`` for principal moments A <= B <= C,
#: that loads with a warning. Vendor files break it by a few to 20 % (pybullet's xarm6 link3:
#: 13 %, allegro hand links: 20 %), from inertias exported about another point than the centre
#: of mass or rounded by hand; the inertia is still positive semi-definite, so M(q) stays
#: positive definite and the simulation well defined, with a model error of that fraction of the
#: link's own rotational inertia. Beyond 25 % the numbers are not a body's (a placeholder such as
#: 0.001 0.001 0.01, or a typo): refused.
TRIANGLE_TOLERANCE = 0.25


def quirk(strict: bool, message: str, consequence: str = "", stacklevel: int = 4) -> None:
    """A defect of a robot file the dynamics can live with: an
    :class:`~armfuzzy.core.errors.ArmfuzzyWarning` of ``message`` and what loading it anyway
    means (``consequence``), or with ``strict`` a :class:`URDFError` refusing it."""
    if strict:
        raise URDFError(message + " (refused: strict=True)")
    warnings.warn(message + consequence, ArmfuzzyWarning, stacklevel=stacklevel)


def check_inertia(
    inertia: np.ndarray, where: str, strict: bool = False, triangle: bool = True
) -> None:
    """Refuse a rotational inertia (3, 3) kg m² that no rigid body has: not positive
    semi-definite, or (``triangle``) principal moments A <= B <= C with A + B < C by more than
    :data:`TRIANGLE_TOLERANCE` of C; a smaller violation loads with a warning (refused with
    ``strict``). ``where`` names the file and the link or body in the messages."""
    eig = np.linalg.eigvalsh(np.asarray(inertia, dtype=float))
    moments = [float(f"{x:.6g}") for x in eig]
    tol = 1e-12 * max(1.0, float(np.abs(eig).max()))
    if eig.min() < -tol:
        raise URDFError(
            f"{where} inertia is not positive semi-definite (principal moments {moments} kg m^2)"
        )
    a, b, c = eig  # ascending: only a + b >= c can fail
    if not triangle or a + b >= c - tol:
        return
    violation = (c - a - b) / c
    message = (
        f"{where} inertia violates the triangle inequality by {violation:.1%} of its largest "
        f"moment (principal moments {moments} kg m^2): no rigid body has it"
    )
    if violation > TRIANGLE_TOLERANCE:
        raise URDFError(
            message + f"; beyond the {TRIANGLE_TOLERANCE:.0%} tolerance "
            "(armfuzzy.robot.urdf.TRIANGLE_TOLERANCE) that loads with a warning"
        )
    quirk(
        strict,
        message + "; loaded as given (M(q) stays positive definite; the link's rotational "
        "inertia is off by about that fraction)",
        stacklevel=5,
    )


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


def check_urdf(path: str | Path, continuous: str = "refuse", strict: bool = False) -> ET.Element:
    """Parse ``path`` and check that it describes a physical, actuated, fixed-base robot.

    Checks: the file exists and is well-formed XML with a ``<robot>`` root; every ``<mass>``
    has a value, finite and >= 0 (0 with non-zero inertia only on the fixed base or a fixed
    link, with a warning); every ``<inertia>`` has all six attributes
    ``ixx ixy ixz iyy iyz izz``, finite, symmetric positive semi-definite and satisfying the
    triangle inequality (ixx + iyy >= izz and permutations; within
    :data:`TRIANGLE_TOLERANCE` with a warning) -- the conditions for a rigid body to exist;
    joint types are known and neither ``floating`` nor ``planar`` (a floating base is not
    supported); no link is the child of two joints (a closed loop is not supported); at least
    one revolute or prismatic joint.

    Parameters
    ----------
    path : path
        The URDF file.
    continuous : {"refuse", "revolute"}
        ``"refuse"``: a ``continuous`` joint is an error. ``"revolute"``: it is accepted (the
        caller builds it as an unbounded revolute joint, see :func:`urdf_xml_for_pinocchio`).
    strict : bool
        Refuse what otherwise loads with an :class:`~armfuzzy.core.errors.ArmfuzzyWarning`.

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

    # How each link is attached: the joint type above it (none for the base).
    attached = {}
    for joint in root.findall("joint"):
        child = joint.find("child")
        parent = joint.find("parent")
        parent_link = parent.get("link", "?") if parent is not None else "?"
        if child is not None and child.get("link") is not None:
            attached[str(child.get("link"))] = (joint.get("type", ""), parent_link)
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
            # zero mass with rotational inertia is not a rigid body. On the fixed base it never
            # moves; fixed to another link, Pinocchio adds its inertia to that link's body.
            kind, parent_link = attached.get(name, ("", ""))
            message = (
                f"{path}: link {name!r} has non-positive mass 0 kg but non-zero inertia "
                f"(max {float(np.abs(inertia).max()):.3g} kg m^2)"
            )
            if name not in attached:
                quirk(strict, message + ": it is the fixed base, which never moves: no effect")
            elif kind == "fixed":
                quirk(
                    strict,
                    message + f": it is fixed to link {parent_link!r}, whose body it is merged "
                    "into with that inertia and no mass",
                )
            else:
                raise URDFError(message + ": a moving link with no mass is not a rigid body")
        check_inertia(inertia, f"{path}: link {name!r}", strict)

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
    path: str | Path,
    package_dirs: Iterable[str | Path] | None = None,
    root=None,
    strict: bool = True,
    missing: list[str] | None = None,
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
    strict : bool
        True (default): a missing mesh is an error. False: one
        :class:`~armfuzzy.core.errors.ArmfuzzyWarning` per missing mesh, which is left out.
    missing : list, optional
        Receives the file names of the meshes not found.

    Returns
    -------
    list of pathlib.Path
        Resolved mesh files, in document order (found ones only).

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
                if missing is not None:
                    missing.append(filename)
                message = (
                    f"{path}: link {link.get('name', '?')!r} visual mesh {filename!r} not found; "
                    f"searched {[str(d) for d in dirs]} (pass package_dirs= or set "
                    "ROS_PACKAGE_PATH)"
                )
                quirk(strict, message, ": animations draw the link without it", stacklevel=3)
                continue
            found.append(resolved)
    return found


def continuous_joints(root: ET.Element) -> list[str]:
    """Names of the ``continuous`` joints of a parsed URDF, in document order."""
    return [j.get("name", "?") for j in root.findall("joint") if j.get("type") == "continuous"]


def has_mimic(root: ET.Element) -> bool:
    """Whether any joint of a parsed URDF carries a ``<mimic>`` tag."""
    return root.find("joint/mimic") is not None


def declared_zero_limits(root: ET.Element) -> dict[str, list[str]]:
    """Actuated joints whose ``<limit>`` declares ``effort="0"`` or ``velocity="0"``:
    ``{"effort": [...], "velocity": [...]}``, joint names in document order."""
    out: dict[str, list[str]] = {"effort": [], "velocity": []}
    for joint in root.findall("joint"):
        limit = joint.find("limit")
        if joint.get("type") not in _SUPPORTED_JOINTS | {"continuous"} or limit is None:
            continue
        for key in out:
            text = limit.get(key)
            if text is not None and float(text) == 0.0:
                out[key].append(joint.get("name", "?"))
    return out


def urdf_xml_for_pinocchio(
    root: ET.Element, path: str | Path, drop_meshes: Iterable[str] = ()
) -> str:
    """The URDF as text with every ``continuous`` joint rewritten as ``revolute``, and the
    ``<visual>`` elements whose mesh file name is in ``drop_meshes`` left out.

    Pinocchio builds a continuous joint as an unbounded revolute joint (``RUBZ``, nq = 2,
    nv = 1: q holds cos and sin), which armfuzzy's nq == nv states cannot carry. As a revolute
    joint it has one angle; its placeholder position limits here are replaced by ±inf (the
    largest double, Pinocchio's "unbounded") once the model is built. The effort and velocity
    limits of a ``<limit>`` element are kept; where there is none, 0 (= not declared).
    Relative mesh file names are made absolute, since the text has no folder of its own.
    """
    root = ET.fromstring(ET.tostring(root))
    urdf_dir = Path(path).resolve().parent
    drop = set(drop_meshes)
    for link in root.findall("link"):
        for visual in link.findall("visual"):
            mesh = visual.find("geometry/mesh")
            if mesh is not None and mesh.get("filename", "") in drop:
                link.remove(visual)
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
