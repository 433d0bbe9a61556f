"""Locating and checking URDF files before Pinocchio reads them.

Pinocchio reports most defects as a generic "does not contain a valid URDF model", silently
accepts a negative mass, and builds a zero-inertia body from ``mass="nan"``. :func:`check_urdf`
checks what Pinocchio does not, and names the file, the link and the offending value.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import URDFError

#: Joint types that Pinocchio maps to one actuated degree of freedom with nq == nv.
_SUPPORTED_JOINTS = {"revolute", "prismatic"}
_ALL_JOINTS = {"revolute", "continuous", "prismatic", "fixed", "floating", "planar"}


def default_urdf_path() -> Path:
    """Path of the packaged thesis arm ``three_link.urdf`` (works from any working directory)."""
    return Path(str(resources.files("armfuzzy").joinpath("data/three_link.urdf")))


def _float(text: str | None, where: str, path: Path) -> float:
    try:
        val = float(text) if text is not None else math.nan
    except ValueError:
        raise URDFError(f"{path}: {where} is not a number: {text!r}") from None
    if not math.isfinite(val):
        raise URDFError(f"{path}: {where} must be finite, got {text!r}")
    return val


def check_urdf(path: str | Path) -> ET.Element:
    """Parse ``path`` and check that it describes a physical, actuated serial robot.

    Checks: the file exists and is well-formed XML with a ``<robot>`` root; every ``<mass>``
    is finite and > 0 (0 is accepted only for a massless placeholder link whose inertia is
    zero too, as in many vendor URDFs); every ``<inertia>`` is finite, symmetric positive
    semi-definite and
    satisfies the triangle inequality (ixx + iyy >= izz and permutations) -- the conditions
    for a rigid body to exist; joint types are known; at least one revolute or prismatic joint.

    Returns the parsed ``<robot>`` element. Raises :class:`~armfuzzy.errors.URDFError`.
    """
    path = Path(path)
    if not path.is_file():
        raise URDFError(f"URDF file not found: {path}")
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
        keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        ixx, ixy, ixz, iyy, iyz, izz = (
            _float(inertia_el.get(k, "0"), f"link {name!r} inertia {k}", path) for k in keys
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

    n_actuated = 0
    for joint in root.findall("joint"):
        jtype = joint.get("type", "")
        jname = joint.get("name", "?")
        if jtype not in _ALL_JOINTS:
            raise URDFError(f"{path}: joint {jname!r} has unknown type {jtype!r}")
        if jtype in ("continuous", "floating", "planar"):
            raise URDFError(
                f"{path}: joint {jname!r} is {jtype!r}; armfuzzy supports revolute and "
                "prismatic joints (nq == nv). Give continuous joints limits as 'revolute'."
            )
        if jtype in _SUPPORTED_JOINTS:
            n_actuated += 1
    if n_actuated == 0:
        raise URDFError(f"{path}: the URDF has no revolute or prismatic joint (zero joints)")
    return root
