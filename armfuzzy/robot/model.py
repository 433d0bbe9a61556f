"""A robot arm loaded from URDF into Pinocchio: dynamics and tool kinematics.

:class:`RobotModel` wraps one ``pinocchio.Model`` and its ``Data``. Every public method accepts
one state, shape ``(n,)``, or a batch, shape ``(..., n)``, and returns arrays with the same leading
axes (the arguments broadcast together, so one ``q`` serves a batch of ``tau``; an empty batch
gives empty arrays). Public methods validate their arguments and their results: finite input
whose result overflows float64 (``v²`` at ``|v|`` ~ 1e155, a prismatic lever arm ~ 1e160 m)
raises :class:`~armfuzzy.core.errors.InputError` naming the input, never returns NaN or inf. The
underscore methods used by the simulator take 2-D ``(batch, n)`` float arrays and skip checks.

Dynamics convention (Pinocchio's): ``M(q) a + C(q, v) v + g(q) = tau``.

Tool kinematics is expressed in the *arm plane*: the frame of the first joint at q = 0. For the
packaged arm that frame has x along world x and y along world z (up), so ``(x, y, phi)`` are the
thesis's planar tool coordinates: ``x = l1 c1 + l2 c12 + l3 c123``, ``phi = q1 + q2 + q3``.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
from pinocchio.robot_wrapper import RobotWrapper

from ..core.errors import ArmfuzzyWarning, InputError, UnreachableError, URDFError
from ..core.validation import as_vector_batch, choice, nonnegative_float, positive_int
from .mjcf import actuator_effort_limits, check_mjcf_bodies, is_mjcf, mjcf_meshes, parse_mjcf
from .urdf import (
    check_inertia,
    check_meshes,
    check_urdf,
    continuous_joints,
    declared_zero_limits,
    default_package_dirs,
    default_urdf_path,
    has_mimic,
    quirk,
    urdf_xml_for_pinocchio,
)

_F64 = np.dtype(np.float64)
_isfinite = math.isfinite
#: Pinocchio's "no limit": limits at or beyond this magnitude are reported as infinite.
_NO_LIMIT = 1e300
_DBL_MAX = float(np.finfo(float).max)


def _cols(x: np.ndarray) -> np.ndarray:
    """``(B, n)`` as the ``(n, B)`` column-major array Pinocchio's batch algorithms take (a view
    when ``x`` is C-contiguous)."""
    return np.ascontiguousarray(x).T


def _flatten(x: np.ndarray, n: int) -> tuple[np.ndarray, tuple[int, ...]]:
    lead = x.shape[:-1]
    return np.ascontiguousarray(x.reshape(-1, n)), lead


def _finite_result(
    out: np.ndarray,
    lead: tuple[int, ...],
    method: str,
    inputs: Mapping[str, np.ndarray],
    model_note: str = "",
) -> np.ndarray:
    """``out`` (one row per flattened batch member) if it is finite everywhere; else an
    :class:`InputError` naming the first member whose result overflowed and the input that is
    largest there (finite inputs can still overflow float64 inside the dynamics, e.g. v²), and
    ``model_note`` (what changed the model's inertias: mass scale, point masses) if any."""
    if np.isfinite(out).all():
        return out
    rows = np.isfinite(out.reshape(out.shape[0], -1)).all(axis=1)
    member = int(np.argmin(rows))
    sizes = {name: float(np.abs(arr[member]).max()) for name, arr in inputs.items()}
    largest = max(sizes, key=lambda name: sizes[name])
    at = ""
    if lead:
        at = f" at batch index {tuple(int(i) for i in np.unravel_index(member, lead))}"
    listing = ", ".join(f"max |{name}| = {size:.3g}" for name, size in sizes.items())
    culprit = f"{largest} is too large"
    if model_note:
        culprit = f"{largest} or the model's inertia is too large"
        listing += f"; {model_note}"
    raise InputError(
        f"{method}: the result overflowed float64 to a non-finite value{at}: {culprit} ({listing})"
    )


def _is_mimic(joint: pin.JointModel) -> bool:
    return joint.shortname() == "JointModelMimic"


def _is_prismatic(joint: pin.JointModel) -> bool:
    # JointModelPX/PY/PZ and JointModelPrismaticUnaligned (a planar joint is refused earlier).
    kind = joint.shortname()
    return kind.startswith("JointModelP") and kind != "JointModelPlanar"


def _mimic_leader(model: pin.Model, j: int) -> int:
    """Joint id of the leader of mimic joint ``j`` (the follower shares its velocity index)."""
    idx_v = model.joints[j].idx_v
    return next(
        i
        for i in range(1, model.njoints)
        if not _is_mimic(model.joints[i])
        and model.joints[i].nv == 1
        and model.joints[i].idx_v == idx_v
    )


def _frame_id(model: pin.Model, name: str) -> int:
    """Id of the frame ``name``; where a joint and a link share it, the link's (body) frame."""
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    order = [pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT]
    ids.sort(
        key=lambda i: order.index(model.frames[i].type) if model.frames[i].type in order else 9
    )
    return ids[0]


def _body_name(model: pin.Model, joint_id: int) -> str:
    """The link a joint moves: the first body frame attached to it (its URDF child link)."""
    for frame in model.frames:
        if frame.parentJoint == joint_id and frame.type == pin.FrameType.BODY:
            return str(frame.name)
    return "?"


def _check_joint_types(model: pin.Model, where: str) -> None:
    """Refuse what the (n,) joint-space state cannot carry: floating bases, multi-DoF joints."""
    for j in range(1, model.njoints):
        joint = model.joints[j]
        kind = joint.shortname()
        name = str(model.names[j])
        if kind == "JointModelFreeFlyer" or (j == 1 and kind in ("JointModelPlanar",)):
            raise URDFError(
                f"{where}: joint {name!r} is a {kind}: a floating (mobile) base is not supported; "
                "armfuzzy models fixed-base arms"
            )
        if _is_mimic(joint):
            continue
        if kind.startswith("JointModelRUB"):
            raise URDFError(
                f"{where}: joint {name!r} is an unbounded revolute joint ({kind}, nq = 2, "
                "nv = 1); armfuzzy needs nq == nv. Build from the URDF with "
                "continuous='revolute' to take it as a revolute joint."
            )
        if joint.nq != 1 or joint.nv != 1:
            raise URDFError(
                f"{where}: joint {name!r} is a {kind} (nq = {joint.nq}, nv = {joint.nv}); "
                "armfuzzy supports one-degree-of-freedom revolute and prismatic joints"
            )


def _check_inertias(model: pin.Model, where: str) -> None:
    """Refuse a model whose forward dynamics (ABA) would divide by zero.

    A moving body that, together with everything attached beyond it, has zero mass and zero
    inertia gives its joint a zero articulated inertia: ABA returns NaN at the first tick. More
    subtle degeneracies (mass only on the joint axis) leave M(q) singular; both are caught here.
    """
    for j in range(1, model.njoints):
        if model.joints[j].nv == 0 and not _is_mimic(model.joints[j]):
            continue
        subtree = model.subtrees[j]
        mass = sum(model.inertias[k].mass for k in subtree)
        rot = sum(float(np.abs(model.inertias[k].inertia).sum()) for k in subtree)
        if mass == 0 and rot == 0:
            raise URDFError(
                f"{where}: joint {str(model.names[j])!r} moves link {_body_name(model, j)!r}, "
                "which (with every link beyond it) has zero mass and zero inertia: forward "
                "dynamics would give NaN. Give the link a mass and inertia, or make the joint "
                "fixed (or lock it)."
            )
    q = pin.neutral(model)
    mass_matrix = pin.crba(model, model.createData(), q)
    scale = max(1.0, float(np.abs(np.diag(mass_matrix)).max()))
    for k in range(1, model.nv + 1):
        # Leading minors: the first one that is not positive definite names the joint.
        eig = np.linalg.eigvalsh(mass_matrix[:k, :k]).min()
        if not eig > 1e-12 * scale:
            j = next(
                i
                for i in range(1, model.njoints)
                if model.joints[i].nv == 1 and model.joints[i].idx_v == k - 1
            )
            _refuse_mass_range(model, where, str(model.names[j]))
            raise URDFError(
                f"{where}: joint {str(model.names[j])!r} (link {_body_name(model, j)!r}) has no "
                "effective inertia about its axis at the neutral configuration (M(q) is "
                "singular): forward dynamics would give NaN"
            )


#: Heaviest over lightest moving body beyond which M(q) loses the light bodies' terms in double
#: precision (rounding 1e-16 x the heavy ones' is their size): the cause named when M(q) is
#: singular, instead of the joint whose effective inertia vanished.
MASS_RANGE = 1e12


def _refuse_mass_range(model: pin.Model, where: str, joint: str) -> None:
    masses = {j: float(model.inertias[j].mass) for j in range(1, model.njoints)}
    positive = {j: m for j, m in masses.items() if m > 0}
    if len(positive) < 2:
        return
    heavy = max(positive, key=positive.__getitem__)
    light = min(positive, key=positive.__getitem__)
    ratio = positive[heavy] / positive[light]
    if ratio > MASS_RANGE:
        raise URDFError(
            f"{where}: link {_body_name(model, heavy)!r} mass {positive[heavy]:g} kg is "
            f"{ratio:.3g} x link {_body_name(model, light)!r}'s ({positive[light]:g} kg), beyond "
            f"{MASS_RANGE:g}: M(q) cannot hold both in double precision (joint {joint!r} is "
            "left with no effective inertia); check that link's mass"
        )


def _check_limits_and_masses(model: pin.Model, where: str) -> None:
    """Refuse impossible physics on every path (URDF, pinocchio.Model, RobotWrapper): a
    negative or non-finite body mass, an inverted position range, a negative effort or velocity
    limit."""
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        name = str(model.names[j])
        values = [inertia.mass, *np.ravel(inertia.lever), *np.ravel(inertia.inertia)]
        if not np.all(np.isfinite(values)):
            raise URDFError(
                f"{where}: link {_body_name(model, j)!r} (joint {name!r}) has a non-finite mass, "
                f"centre of mass or inertia (mass {inertia.mass} kg)"
            )
        if inertia.mass < 0:
            raise URDFError(
                f"{where}: link {_body_name(model, j)!r} (joint {name!r}) has negative mass "
                f"{inertia.mass:g} kg"
            )
        # Positive semi-definite only: a body merged from fixed links may carry a triangle
        # violation its URDF link was already warned about.
        body = f"{where}: link {_body_name(model, j)!r} (joint {name!r})"
        check_inertia(np.asarray(inertia.inertia), body, triangle=False)
        joint = model.joints[j]
        if joint.nq != 1:
            continue
        unit = "m" if _is_prismatic(joint) else "rad"
        lo = float(model.lowerPositionLimit[joint.idx_q])
        hi = float(model.upperPositionLimit[joint.idx_q])
        if lo > hi:
            raise URDFError(
                f"{where}: joint {name!r} has an inverted position range: lower {lo:g} {unit} > "
                f"upper {hi:g} {unit}"
            )
        for what, limit in (
            ("effort", model.effortLimit[joint.idx_v]),
            ("velocity", model.velocityLimit[joint.idx_v]),
        ):
            if not limit >= 0:  # NaN too
                raise URDFError(
                    f"{where}: joint {name!r} has {what} limit {limit:g} (must be >= 0)"
                )


class RobotModel:
    """A fixed-base robot arm in Pinocchio: dynamics, limits and tool kinematics.

    Parameters
    ----------
    source : path, pinocchio.Model or pinocchio.RobotWrapper, optional
        A URDF or MJCF (MuJoCo XML, root ``<mujoco>``) file, a Pinocchio model (copied; never
        modified) or a ``RobotWrapper`` (its ``model`` and ``visual_model``). Default: the
        packaged thesis arm (:func:`armfuzzy.robot.urdf.default_urdf_path`). An MJCF arm's
        effort limits come from ``actuatorfrcrange`` and its actuators (``ctrlrange`` ×
        ``gear``, ``forcerange``; :mod:`armfuzzy.robot.mjcf`).
    tool_frame : str, optional
        Frame whose pose is the tool pose. Default: a frame named ``"tool"`` if present, else
        the last frame of the model, announced with an
        :class:`~armfuzzy.core.errors.ArmfuzzyWarning`.
    locked_joints : sequence of str, optional
        Joints fixed at their value in ``q_ref`` (Pinocchio's ``buildReducedModel``), e.g. a
        gripper's fingers. A mimic joint whose leader is locked is locked with it.
    q_ref : array_like or mapping of str to float, optional
        Reference configuration of the full model for the locked joints [rad or m]: an array
        of the full model's ``nq`` values or ``{joint name: value}`` (others neutral). Default:
        the neutral configuration (zeros).
    continuous : {"refuse", "revolute"}
        URDF ``continuous`` joints: ``"refuse"`` (default) raises :class:`URDFError`;
        ``"revolute"`` builds them as revolute joints with no position limit.
    visual_model : pinocchio.GeometryModel, optional
        Visual geometry of a ``pinocchio.Model`` source (for animations).
    package_dirs : sequence of path, optional
        Extra folders to search for ``package://`` meshes of a URDF source, before
        :func:`armfuzzy.robot.urdf.default_package_dirs`.
    check_visual_meshes : bool
        URDF source: check at load that every visual mesh file exists (default True); one
        that is missing is a warning and left out of :attr:`visual_model`.
    strict : bool
        Refuse what otherwise loads with a warning (:func:`armfuzzy.robot.urdf.check_urdf`: a
        massless link with inertia on the base or a fixed joint, a small triangle-inequality
        violation; a missing visual mesh). Impossible physics is refused either way.
    payload_rating : float kg, optional
        The tool payload the arm is rated for (a datasheet value); default None: derived from
        the limits (:func:`armfuzzy.robot.envelope.rated_payload`). The controllers' defaults
        are sized to hold it (:mod:`armfuzzy.control.sizing`).
    joint_friction : {"plant", "ignore"}
        What the file's joint ``damping`` (URDF ``<dynamics damping>``, MJCF ``damping``) and
        ``friction`` (``frictionloss``) become: ``"plant"`` (default) the plant's viscous and
        Coulomb friction in every simulation (:attr:`joint_damping`, :attr:`joint_friction`;
        the controllers' models do not know it); ``"ignore"`` leaves them out, on purpose.

    Attributes
    ----------
    model, data : pinocchio.Model, pinocchio.Data
        The (reduced) model and its workspace.
    n : int
        Number of actuated joints (``model.nv``).
    joint_names : list of str
        The actuated joints, in the order of q.
    tool_frame : str
    urdf_path : pathlib.Path or None
        The URDF file, None for an MJCF, ``pinocchio.Model`` or ``RobotWrapper`` source.
    source_path : pathlib.Path or None
        The URDF or MJCF file, None for a ``pinocchio.Model`` or ``RobotWrapper`` source.
    joint_damping, joint_friction : (n,) N m s/rad (N s/m), N m (N)
        Viscous and Coulomb joint friction of the plant (see ``joint_friction=``).
    joint_units : tuple of str
        ``"rad"`` or ``"m"`` per joint (revolute or prismatic): positions in it, velocities in
        it per second, efforts in N m or N.
    package_dirs : list of pathlib.Path
        Folders searched for ``package://`` meshes (empty for a ``pinocchio.Model``).
    locked_joints : tuple of str
        The joints locked (including mimic joints locked with their leader).
    threads : int
        OpenMP threads of Pinocchio's batch algorithms (``abaInParallel``, ``rneaInParallel``),
        used from 2 arms on; default 1. Measured on this 2-core machine (ABA, one call):
        with a core free, 2 threads take 0.37 ms instead of 0.70 ms for 1,000 states but
        0.22 ms instead of 8 µs for 10; when other processes keep both cores busy, 2 threads
        took 27 ms instead of 1.8 ms for 1,000 states (median), because OpenMP's threads spin
        at the join waiting for a thread the OS has descheduled (``OMP_WAIT_POLICY=PASSIVE``
        removes that collapse but makes small batches slower still). Raise it only for large
        batches on a machine that is otherwise idle.

    Notes
    -----
    Limits (:attr:`effort_limit`, :attr:`velocity_limit`, :attr:`position_lower`,
    :attr:`position_upper`) are read from the model. The packaged thesis arm declares
    ``effort="10000"`` N m on every joint: a placeholder, not an actuator rating. The thesis
    models no actuator and its reproduction runs unsaturated (its SMC peaks near 15 kN m under
    Disturbance I, above the placeholder); :attr:`is_thesis_arm` tells such a model apart.

    Mimic joints (URDF ``<mimic>``) are honoured: the follower has no coordinate of its own
    and moves with its leader. Pinocchio's ABA does not support them, so such a model's
    forward dynamics solves ``M(q) a = tau - C v - g`` instead (slower, same result).
    """

    def __init__(
        self,
        source: str | Path | pin.Model | RobotWrapper | None = None,
        tool_frame: str | None = None,
        *,
        locked_joints: Sequence[str] | None = None,
        q_ref: np.ndarray | Mapping[str, float] | None = None,
        continuous: str = "refuse",
        visual_model: pin.GeometryModel | None = None,
        package_dirs: Iterable[str | Path] | None = None,
        check_visual_meshes: bool = True,
        strict: bool = False,
        joint_friction: str = "plant",
        payload_rating: float | None = None,
    ):
        choice(continuous, ("refuse", "revolute"), "continuous")
        choice(joint_friction, ("plant", "ignore"), "joint_friction")
        if not isinstance(strict, bool):
            raise InputError(f"strict must be True or False, got {strict!r}")
        if payload_rating is not None:
            payload_rating = nonnegative_float(payload_rating, "payload_rating", "kg")
        self.payload_rating: float | None = payload_rating
        self.urdf_path: Path | None = None
        self.source_path: Path | None = None
        self._mjcf = False
        self._missing_meshes: list[str] = []
        self.package_dirs: list[Path] = []
        self._urdf_xml: str | None = None  # rewritten URDF text, when continuous joints were
        self._visual_cache: pin.GeometryModel | None = None
        if isinstance(source, RobotWrapper):
            visual_model = source.visual_model if visual_model is None else visual_model
            source = source.model
        if isinstance(source, pin.Model):
            where = f"pinocchio.Model {str(source.name)!r}"
            full = pin.Model(source)
            if not isinstance(visual_model, (pin.GeometryModel, type(None))):
                raise InputError(
                    f"visual_model must be a pinocchio.GeometryModel, got {type(visual_model)}"
                )
            self._visual_cache = visual_model
        else:
            if visual_model is not None:
                raise InputError("visual_model is for a pinocchio.Model source; a URDF has its own")
            if not isinstance(source, (str, os.PathLike, type(None))):
                raise InputError(
                    "source must be a URDF path, a pinocchio.Model or a RobotWrapper, "
                    f"got {type(source).__name__}"
                )
            path = Path(source) if source is not None else default_urdf_path()
            where = str(path)
            if is_mjcf(path):
                full = self._build_from_mjcf(path, check_visual_meshes, strict)
            else:
                full = self._build_from_urdf(
                    path, continuous, package_dirs, check_visual_meshes, strict
                )
            self.source_path = path
        _check_joint_types(full, where)
        with np.errstate(all="ignore"):  # an absurd mass overflows: named below, not warned
            _check_limits_and_masses(full, where)
        self._where = where
        self._full_model = full
        model, locked, self._locked_ids, self._q_ref = self._reduce(
            full, locked_joints, q_ref, where
        )
        self.locked_joints = locked
        if locked and self._visual_cache is not None:
            _, self._visual_cache = pin.buildReducedModel(
                full, self._visual_cache, self._locked_ids, self._q_ref
            )
        if model.nv == 0:
            raise URDFError(f"{where}: the model has zero joints")
        with np.errstate(all="ignore"):
            _check_inertias(model, where)
        self._init_from_model(model, tool_frame)
        self._init_friction(joint_friction)

    def _init_friction(self, mode: str) -> None:
        damping = np.array([self.model.damping[self.model.joints[j].idx_v] for j in self._dofs])
        friction = np.array([self.model.friction[self.model.joints[j].idx_v] for j in self._dofs])
        for what, values in (("damping", damping), ("friction", friction)):
            bad = np.flatnonzero(~(values >= 0))  # NaN too
            if bad.size:
                j = int(bad[0])
                raise URDFError(
                    f"{self._where}: joint {self.joint_names[j]!r} has {what} {values[j]:g} "
                    "(must be finite and >= 0)"
                )
        if mode == "ignore":
            damping, friction = np.zeros(self.n), np.zeros(self.n)
        self.joint_damping = damping
        self.joint_friction = friction

    def _build_from_mjcf(self, path: Path, check_visual_meshes: bool, strict: bool) -> pin.Model:
        root = parse_mjcf(path)
        with np.errstate(all="ignore"):
            check_mjcf_bodies(root, path, strict=strict)
        if check_visual_meshes:
            for name, mesh in mjcf_meshes(root, path):
                if mesh.is_file():
                    continue
                message = f"{path}: mesh {name!r} file {str(mesh)!r} not found"
                quirk(strict, message, ": animations draw the arm as a stick figure")
                self._missing_meshes.append(str(mesh))
        try:
            model = pin.buildModelFromMJCF(str(path))
        except (ValueError, RuntimeError) as exc:
            raise URDFError(f"{path}: Pinocchio could not build a model: {exc}") from None
        _check_joint_types(model, str(path))  # before the actuators: a merged joint named
        effort = np.array(model.effortLimit, dtype=float)
        for joint, limit in actuator_effort_limits(root, path).items():
            if not model.existJointName(joint):
                raise URDFError(f"{path}: an actuator drives joint {joint!r}, which is not defined")
            idx = model.joints[model.getJointId(joint)].idx_v
            effort[idx] = min(limit, effort[idx]) if effort[idx] > 0 else limit
        model.effortLimit = effort
        self._mjcf = True
        return model

    def _build_from_urdf(
        self, path, continuous, package_dirs, check_visual_meshes, strict
    ) -> pin.Model:
        with np.errstate(all="ignore"):
            root = check_urdf(path, continuous=continuous, strict=strict)
        dirs = [Path(d) for d in package_dirs] if package_dirs is not None else []
        self.package_dirs = dirs + [d for d in default_package_dirs(path) if d not in dirs]
        if check_visual_meshes:
            check_meshes(
                path, self.package_dirs, root=root, strict=strict, missing=self._missing_meshes
            )
        zero = {what: joints for what, joints in declared_zero_limits(root).items() if joints}
        if zero:
            listing = "; ".join(
                f'{what}="0" on {", ".join(joints)}' for what, joints in zero.items()
            )
            warnings.warn(
                f"{path}: {listing}: the URDF format gives 0 no meaning of its own and urdfdom "
                "writes 0 where the attribute is absent, so armfuzzy reads it as no limit "
                "declared"
                + (
                    " (no saturation; the disturbance scenarios size from a stand-in rating)"
                    if "effort" in zero
                    else ""
                ),
                ArmfuzzyWarning,
                stacklevel=4,
            )
        rewritten = continuous_joints(root)
        mimic = has_mimic(root)
        try:
            if rewritten or self._missing_meshes:
                self._urdf_xml = urdf_xml_for_pinocchio(root, path, self._missing_meshes)
                model = pin.buildModelFromXML(self._urdf_xml, mimic=mimic)
            else:
                model = pin.buildModelFromUrdf(str(path), mimic=mimic)
        except (ValueError, RuntimeError) as exc:
            raise URDFError(f"{path}: Pinocchio could not build a model: {exc}") from None
        if rewritten:
            lower, upper = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
            for name in rewritten:
                idx = model.joints[model.getJointId(name)].idx_q
                lower[idx], upper[idx] = -_DBL_MAX, _DBL_MAX
            model.lowerPositionLimit, model.upperPositionLimit = lower, upper
        self.urdf_path = path
        return model

    @staticmethod
    def _reduce(full: pin.Model, locked_joints, q_ref, where: str):
        if locked_joints is None or len(locked_joints) == 0:
            if q_ref is not None:
                raise InputError("q_ref is the reference of locked_joints; none are locked")
            return full, (), [], None
        if isinstance(locked_joints, str):
            raise InputError(f"locked_joints must be a list of joint names, got {locked_joints!r}")
        valid = [str(name) for name in full.names[1:]]
        for name in locked_joints:
            if name not in valid:
                raise InputError(
                    f"locked joint {name!r} is not a joint of {where}; joints: {valid}"
                )
        ids = {full.getJointId(name) for name in locked_joints}
        # Pinocchio cannot lock a leader and keep its follower: lock mimic followers too.
        for j in range(1, full.njoints):
            if _is_mimic(full.joints[j]) and _mimic_leader(full, j) in ids:
                ids.add(j)
        q0 = pin.neutral(full)
        if isinstance(q_ref, Mapping):
            for name, value in q_ref.items():
                if name not in valid or full.joints[full.getJointId(name)].nq != 1:
                    raise InputError(
                        f"q_ref names {name!r}, not a joint with a coordinate; joints: {valid}"
                    )
                q0[full.joints[full.getJointId(name)].idx_q] = float(value)
        elif q_ref is not None:
            q0 = np.asarray(q_ref, dtype=float).copy()
            if q0.shape != (full.nq,):
                raise InputError(
                    f"q_ref must have shape ({full.nq},) (the full model), got {q0.shape}"
                )
        if not np.all(np.isfinite(q0)):
            raise InputError(f"q_ref must be finite, got {q0}")
        try:
            reduced = pin.buildReducedModel(full, sorted(ids), q0)
        except (ValueError, RuntimeError) as exc:
            raise InputError(f"{where}: cannot lock {list(locked_joints)}: {exc}") from None
        names = tuple(str(full.names[j]) for j in sorted(ids))
        return reduced, names, sorted(ids), q0

    def _init_from_model(self, model: pin.Model, tool_frame: str | None) -> None:
        self.model = model
        self.data = model.createData()
        self.n = int(model.nv)
        # Joints with a coordinate of their own, in the order of q (mimic followers have none).
        self._dofs = sorted(
            (
                j
                for j in range(1, model.njoints)
                if model.joints[j].nv == 1 and not _is_mimic(model.joints[j])
            ),
            key=lambda j: model.joints[j].idx_v,
        )
        self._mimic = any(_is_mimic(model.joints[j]) for j in range(1, model.njoints))
        self.joint_names = [str(model.names[j]) for j in self._dofs]
        self.joint_units = tuple(
            "m" if _is_prismatic(model.joints[j]) else "rad" for j in self._dofs
        )
        # Index into the (n,) mass scale for each joint's body; a follower scales with its leader.
        self._scale_of = [0] + [
            model.joints[_mimic_leader(model, j) if _is_mimic(model.joints[j]) else j].idx_v
            for j in range(1, model.njoints)
        ]
        if tool_frame is None:
            if model.existFrame("tool"):
                tool_frame = "tool"
            else:
                tool_frame = str(model.frames[-1].name)
                warnings.warn(
                    f"{self._where}: no tool frame given and none named 'tool': the tool is "
                    f"the last frame, {tool_frame!r} (pass tool_frame= or --tool-frame)",
                    ArmfuzzyWarning,
                    stacklevel=3,
                )
        if not isinstance(tool_frame, str) or not model.existFrame(tool_frame):
            names = [str(f.name) for f in model.frames]
            raise InputError(f"tool frame {tool_frame!r} not in {self._where}; frames: {names}")
        self.tool_frame = tool_frame
        self._tool_id = _frame_id(model, tool_frame)
        self._shape = (self.n,)
        self._threads = 1  # see the class docstring: measured, 1 is the robust default
        self._pool_cache: pin.ModelPool | None = None
        self._nominal_inertias = [pin.Inertia(inertia) for inertia in model.inertias]
        self._mass_scale = np.ones(self.n)
        self._payloads: list[tuple[str, float, np.ndarray, int, pin.Inertia]] = []
        self._payload_active = True
        self._thesis = (
            self.urdf_path is not None
            and self.urdf_path.resolve() == default_urdf_path().resolve()
            and not self.locked_joints
        )
        # Arm plane: placement of joint 1's frame at q = 0 (fixed: the base does not move).
        data0 = model.createData()
        pin.forwardKinematics(model, data0, pin.neutral(model))
        self._plane = pin.SE3(data0.oMi[self._dofs[0]])
        self._plane_rot_t = np.ascontiguousarray(self._plane.rotation.T)

    @property
    def tool_frame_id(self) -> int:
        """Index of :attr:`tool_frame` in ``model.frames`` (its body frame where a joint and a
        link share the name)."""
        return self._tool_id

    @property
    def threads(self) -> int:
        """OpenMP threads of Pinocchio's batch algorithms (see the class docstring)."""
        return self._threads

    @threads.setter
    def threads(self, value: int) -> None:
        self._threads = positive_int(value, "threads")
        self._pool_cache = None  # the pool holds one Data per thread: rebuild it

    def __repr__(self) -> str:
        source = str(self.urdf_path) if self.urdf_path is not None else self._where
        return f"RobotModel({source!r}, n={self.n}, tool_frame={self.tool_frame!r})"

    # ------------------------------------------------------------------ identity, visuals
    @property
    def is_thesis_arm(self) -> bool:
        """True for the packaged thesis arm (its URDF, no joint locked), whatever its masses.

        Its limits are placeholders (``effort="10000"``); controller defaults use the
        ``thesis`` preset for it and its reproduction runs unsaturated.
        """
        return self._thesis

    @property
    def visual_model(self) -> pin.GeometryModel | None:
        """Visual geometry matching :attr:`model` (locked joints applied), or None.

        Built from the URDF on first use (meshes resolved through :attr:`package_dirs`); for a
        ``pinocchio.Model`` source, the geometry given to the constructor.
        """
        if self._mjcf and self._missing_meshes:
            return None  # Pinocchio cannot build it without them: the stick figure instead
        if self._visual_cache is None and self._mjcf and self.source_path is not None:
            try:
                geom = pin.buildGeomFromMJCF(
                    self._full_model, str(self.source_path), pin.GeometryType.VISUAL
                )
            except (ValueError, RuntimeError) as exc:
                raise URDFError(
                    f"{self.source_path}: cannot load the visual geometry: {exc}"
                ) from None
            if self.locked_joints:
                _, geom = pin.buildReducedModel(
                    self._full_model, geom, self._locked_ids, self._q_ref
                )
            self._visual_cache = geom
        if self._visual_cache is None and self.urdf_path is not None:
            full, dirs = self._full_model, [str(d) for d in self.package_dirs]
            kind = pin.GeometryType.VISUAL
            try:
                if self._urdf_xml is not None:
                    geom = pin.buildGeomFromUrdfString(
                        full, self._urdf_xml, kind, package_dirs=dirs
                    )
                else:
                    geom = pin.buildGeomFromUrdf(full, str(self.urdf_path), kind, package_dirs=dirs)
            except (ValueError, RuntimeError) as exc:
                raise URDFError(
                    f"{self.urdf_path}: cannot load the visual geometry: {exc}"
                ) from None
            if self.locked_joints:
                _, geom = pin.buildReducedModel(full, geom, self._locked_ids, self._q_ref)
            self._visual_cache = geom
        return self._visual_cache

    # ------------------------------------------------------------------ limits
    @property
    def effort_limit(self) -> np.ndarray:
        """Effort limit of each joint [N m; N for a prismatic joint], shape ``(n,)``.

        ``inf`` where the model declares none (a URDF ``effort`` of 0 or absent, or
        Pinocchio's unbounded default). For the thesis arm, 10000: a placeholder.
        """
        e = np.array(self.model.effortLimit, dtype=float)
        e[~(e > 0) | (e >= _NO_LIMIT)] = np.inf
        return e

    @property
    def velocity_limit(self) -> np.ndarray:
        """Velocity limit of each joint [rad/s; m/s], shape ``(n,)``; ``inf`` where none."""
        v = np.array(self.model.velocityLimit, dtype=float)
        v[~(v > 0) | (v >= _NO_LIMIT)] = np.inf
        return v

    def _position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.array(self.model.lowerPositionLimit, dtype=float)
        hi = np.array(self.model.upperPositionLimit, dtype=float)
        # lower = upper = 0 is what a URDF without lower/upper leaves: no limit declared.
        none = (lo == 0) & (hi == 0)
        lo[none | (lo <= -_NO_LIMIT)] = -np.inf
        hi[none | (hi >= _NO_LIMIT)] = np.inf
        return lo, hi

    @property
    def position_lower(self) -> np.ndarray:
        """Lower position limit of each joint [rad; m], shape ``(n,)``; ``-inf`` where none."""
        return self._position_limits()[0]

    @property
    def position_upper(self) -> np.ndarray:
        """Upper position limit of each joint [rad; m], shape ``(n,)``; ``inf`` where none."""
        return self._position_limits()[1]

    @property
    def has_effort_limits(self) -> bool:
        """Whether any joint declares a finite effort limit."""
        return bool(np.isfinite(self.effort_limit).any())

    # ------------------------------------------------------------------ parameters
    @property
    def link_masses(self) -> np.ndarray:
        """Current mass [kg] of each joint's body, shape ``(n,)`` (fixed links merged in,
        attached point masses included while active)."""
        return np.array([self.model.inertias[j].mass for j in self._dofs])

    @property
    def mass_scale(self) -> np.ndarray:
        """Current scale of each body's inertia relative to the URDF, shape ``(n,)``."""
        return self._mass_scale.copy()

    def set_mass_scale(self, scale: float | np.ndarray) -> None:
        """Scale each body's mass (and rotational inertia with it) relative to the URDF values.

        The centre of mass stays where it is, so the body behaves as the same shape of a denser
        material (the payload scenario of SPEC section 4). Takes effect at once; no URDF
        reload. Point masses from :meth:`with_point_mass` are not scaled.

        Parameters
        ----------
        scale : float or (n,) array
            Scale of each joint's body, > 0 (a mimic follower's body takes its leader's).
        """
        try:
            raw = np.asarray(scale, dtype=float)
        except (TypeError, ValueError):
            raise InputError(
                f"mass scale must be a number or {self.n} numbers, got {scale!r}"
            ) from None
        if raw.ndim > 1 or (raw.ndim == 1 and raw.size != self.n):
            raise InputError(
                f"mass scale has shape {raw.shape}; this arm has {self.n} joints: give one "
                f"scale or {self.n} (one per joint)"
            )
        s = np.broadcast_to(raw, (self.n,))
        bad = np.flatnonzero(~np.isfinite(s) | (s <= 0))
        if bad.size:
            raise InputError(
                "mass scale must be finite and > 0: "
                + ", ".join(f"joint {self.joint_names[j]!r} {s[j]:g}" for j in bad)
            )
        if np.array_equal(s, self._mass_scale):
            return
        self._mass_scale = s.copy()
        self._apply_inertias()

    def _apply_inertias(self) -> None:
        s = self._mass_scale
        for j in range(1, self.model.njoints):
            nominal = self._nominal_inertias[j]
            k = s[self._scale_of[j]]
            inertia = pin.Inertia(nominal.mass * k, nominal.lever, nominal.inertia * k)
            if self._payload_active:
                for payload in self._payloads:
                    if payload[3] == j:
                        inertia = inertia + payload[4]
            self.model.inertias[j] = inertia
        self._pool_cache = None  # the pool holds copies of the model: rebuild with the new masses

    def with_point_mass(
        self, frame: str, mass: float, offset: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0)
    ) -> RobotModel:
        """A copy of this model carrying a point mass fixed to ``frame`` (a payload as a body).

        The point mass (no rotational inertia of its own) is added to the inertia of the body
        that ``frame`` moves with (its parent joint's body), so M(q), C(q, v) and g(q) include
        it exactly. This model is unchanged. Point masses accumulate over repeated calls.

        Parameters
        ----------
        frame : str
            A frame of the model (e.g. the tool frame).
        mass : float
            Mass [kg], finite and >= 0.
        offset : (3,) array_like
            Position of the mass in ``frame`` [m].

        Returns
        -------
        RobotModel
            The copy, with the point mass active (see :meth:`set_payload_active`).
        """
        if not isinstance(frame, str) or not self.model.existFrame(frame):
            names = [str(f.name) for f in self.model.frames]
            raise InputError(f"payload frame {frame!r} not in {self._where}; frames: {names}")
        try:
            m = float(mass)
        except (TypeError, ValueError):
            raise InputError(f"payload mass must be a number in kg, got {mass!r}") from None
        if not (math.isfinite(m) and m >= 0):
            raise InputError(f"payload mass must be finite and >= 0 kg, got {mass!r}")
        p = np.asarray(offset, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InputError(f"payload offset must be 3 finite values in m, got {offset!r}")
        fid = _frame_id(self.model, frame)
        joint = int(self.model.frames[fid].parentJoint)
        if joint == 0:
            raise InputError(
                f"payload frame {frame!r} is fixed to the base: a mass there does not move"
            )
        point = self.model.frames[fid].placement.act(p)  # in the parent joint's frame
        inertia = pin.Inertia(m, point, np.zeros((3, 3)))
        other = self.copy()
        other._payloads.append((frame, m, p.copy(), joint, inertia))
        other._apply_inertias()
        return other

    @property
    def payloads(self) -> list[tuple[str, float, np.ndarray]]:
        """The attached point masses: ``(frame, mass [kg], offset [m])`` each."""
        return [(f, m, p.copy()) for f, m, p, _, _ in self._payloads]

    @property
    def payload_active(self) -> bool:
        """Whether the attached point masses are part of the dynamics now."""
        return self._payload_active

    def set_payload_active(self, active: bool) -> None:
        """Switch the attached point masses in or out of the dynamics, at once, no reload.

        Cheap when nothing changes (the simulator may call it every tick); a change costs one
        pass over the bodies.

        Parameters
        ----------
        active : bool
            True: the point masses from :meth:`with_point_mass` count; False: the bare arm.
        """
        active = bool(active)
        if active == self._payload_active:
            return
        self._payload_active = active
        self._apply_inertias()

    def copy(self) -> RobotModel:
        """An independent model (own ``pin.Model`` and ``Data``) with the same current masses
        and point masses (the visual geometry is shared: it is never modified)."""
        other = RobotModel.__new__(RobotModel)
        other.__dict__.update(self.__dict__)
        other.model = pin.Model(self.model)
        other.data = other.model.createData()
        other._mass_scale = self._mass_scale.copy()
        other.joint_damping = self.joint_damping.copy()
        other.joint_friction = self.joint_friction.copy()
        other._payloads = list(self._payloads)
        other._pool_cache = None
        return other

    # ------------------------------------------------------------------ dynamics
    def mass(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q) [kg m^2] (CRBA, full symmetric): ``(..., n, n)``."""
        if self._plain(q) and _isfinite(sum(q.tolist())):
            # Pinocchio's Python crba already mirrors the upper triangle and returns a copy.
            out = pin.crba(self.model, self.data, q)
            # A sum is finite only if every term is; else the checked path says what overflowed.
            if _isfinite(sum(out.ravel().tolist())):
                return out
        qb, lead = _flatten(as_vector_batch(q, self.n, "q"), self.n)
        out = self._finite(self._mass(qb), lead, "mass(q)", {"q": qb})
        return out.reshape(*lead, self.n, self.n)

    def coriolis(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Coriolis matrix C(q, v) with Ṁ = C + Cᵀ: ``(..., n, n)``."""
        (qb, vb), lead = self._batch("coriolis(q, v)", (q, "q"), (v, "v"))
        out = np.empty((qb.shape[0], self.n, self.n))
        for i in range(qb.shape[0]):
            out[i] = pin.computeCoriolisMatrix(self.model, self.data, qb[i], vb[i])
        out = self._finite(out, lead, "coriolis(q, v)", {"q": qb, "v": vb})
        return out.reshape(*lead, self.n, self.n)

    def nle(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Nonlinear effects C(q, v) v + g(q) [N m] (RNEA with a = 0): ``(..., n)``."""
        if self._plain(q) and self._plain(v) and _isfinite(sum(q.tolist()) + sum(v.tolist())):
            out = pin.nonLinearEffects(self.model, self.data, q, v)
            if _isfinite(sum(out.tolist())):
                return out
        (qb, vb), lead = self._batch("nle(q, v)", (q, "q"), (v, "v"))
        out = self._finite(self._nle(qb, vb), lead, "nle(q, v)", {"q": qb, "v": vb})
        return out.reshape(*lead, self.n)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque g(q) [N m]: ``(..., n)``."""
        if self._plain(q) and _isfinite(sum(q.tolist())):
            out = pin.computeGeneralizedGravity(self.model, self.data, q)
            if _isfinite(sum(out.tolist())):
                return out
        qb, lead = _flatten(as_vector_batch(q, self.n, "q"), self.n)
        out = np.empty_like(qb)
        for i in range(qb.shape[0]):
            out[i] = pin.computeGeneralizedGravity(self.model, self.data, qb[i])
        return self._finite(out, lead, "gravity(q)", {"q": qb}).reshape(*lead, self.n)

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint acceleration a [rad/s^2] = M⁻¹(tau − C v − g) by ABA: ``(..., n)``."""
        if (
            self._plain(q)
            and self._plain(v)
            and self._plain(tau)
            and _isfinite(sum(q.tolist()) + sum(v.tolist()) + sum(tau.tolist()))
            and not self._mimic
        ):
            out = pin.aba(self.model, self.data, q, v, tau)
            if _isfinite(sum(out.tolist())):
                return out
        method = "forward_dynamics(q, v, tau)"
        (qb, vb, taub), lead = self._batch(method, (q, "q"), (v, "v"), (tau, "tau"))
        with np.errstate(all="ignore"):  # the mimic path's solve; overflow is reported below
            out = self._aba(qb, vb, taub)
        inputs = {"q": qb, "v": vb, "tau": taub}
        return self._finite(out, lead, method, inputs).reshape(*lead, self.n)

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Joint torque tau [N m] = M a + C v + g by RNEA: ``(..., n)``."""
        method = "inverse_dynamics(q, v, a)"
        (qb, vb, ab), lead = self._batch(method, (q, "q"), (v, "v"), (a, "a"))
        out = np.empty_like(qb)
        for i in range(qb.shape[0]):
            out[i] = pin.rnea(self.model, self.data, qb[i], vb[i], ab[i])
        inputs = {"q": qb, "v": vb, "a": ab}
        return self._finite(out, lead, method, inputs).reshape(*lead, self.n)

    def energy(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Total mechanical energy [J], kinetic ½ vᵀ M v plus gravity potential: ``(...)``."""
        (qb, vb), lead = self._batch("energy(q, v)", (q, "q"), (v, "v"))
        out = np.empty(qb.shape[0])
        with np.errstate(all="ignore"):  # overflow (v² beyond float64) is reported below
            for i in range(qb.shape[0]):
                if self._mimic:
                    out[i] = self._energy_mimic(qb[i], vb[i])
                    continue
                kin = pin.computeKineticEnergy(self.model, self.data, qb[i], vb[i])
                out[i] = kin + pin.computePotentialEnergy(self.model, self.data, qb[i])
        return self._finite(out, lead, "energy(q, v)", {"q": qb, "v": vb}).reshape(lead)

    def _energy_mimic(self, q: np.ndarray, v: np.ndarray) -> float:
        # Pinocchio's energy algorithms refuse mimic joints; ½ vᵀ M v and −Σ m gᵀ c are exact.
        kin = 0.5 * float(v @ pin.crba(self.model, self.data, q) @ v)
        pin.forwardKinematics(self.model, self.data, q)
        gravity = self.model.gravity.linear
        pot = 0.0
        for j in range(1, self.model.njoints):
            inertia = self.model.inertias[j]
            com = self.data.oMi[j].act(inertia.lever)
            pot -= inertia.mass * float(gravity @ com)
        return kin + pot

    # ------------------------------------------------------------------ kinematics
    def fk(self, q: np.ndarray) -> np.ndarray:
        """Planar tool pose ``(x [m], y [m], phi [rad])`` in the arm plane: ``(..., 3)``.

        ``phi`` is the angle of the tool frame's x axis in the plane, wrapped to (−π, π].
        """
        qb, lead = _flatten(as_vector_batch(q, self.n, "q"), self.n)
        out = np.empty((qb.shape[0], 3))
        with np.errstate(all="ignore"):  # a prismatic q beyond float64 range: reported below
            for i in range(qb.shape[0]):
                pin.framesForwardKinematics(self.model, self.data, qb[i])
                pose = self._plane.actInv(self.data.oMf[self._tool_id])
                out[i, :2] = pose.translation[:2]
                out[i, 2] = np.arctan2(pose.rotation[1, 0], pose.rotation[0, 0])
        return self._finite(out, lead, "fk(q)", {"q": qb}).reshape(*lead, 3)

    def tool_position(self, q: np.ndarray) -> np.ndarray:
        """Tool frame origin in the world frame [m]: ``(..., 3)``."""
        qb, lead = _flatten(as_vector_batch(q, self.n, "q"), self.n)
        out = np.empty((qb.shape[0], 3))
        for i in range(qb.shape[0]):
            pin.framesForwardKinematics(self.model, self.data, qb[i])
            out[i] = self.data.oMf[self._tool_id].translation
        return self._finite(out, lead, "tool_position(q)", {"q": qb}).reshape(*lead, 3)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Jacobian of the planar tool pose ``(x, y, phi)`` w.r.t. q: ``(..., 3, n)``.

        For the 3R arm its determinant is ``l1 l2 sin(q2)``: singular at q2 = 0 or π.
        """
        qb, lead = _flatten(as_vector_batch(q, self.n, "q"), self.n)
        out = np.empty((qb.shape[0], 3, self.n))
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        with np.errstate(all="ignore"):  # a prismatic q beyond float64 range: reported below
            for i in range(qb.shape[0]):
                jac = pin.computeFrameJacobian(self.model, self.data, qb[i], self._tool_id, frame)
                lin = self._plane_rot_t @ jac[:3]
                ang = self._plane_rot_t @ jac[3:]
                out[i, :2] = lin[:2]
                out[i, 2] = ang[2]
        return self._finite(out, lead, "jacobian(q)", {"q": qb}).reshape(*lead, 3, self.n)

    def planar_link_lengths(self) -> np.ndarray:
        """Link lengths ``(l1, l2, l3)`` [m] of a planar 3R arm (joint-to-joint, joint-to-tool).

        Raises :class:`InputError` if the model is not a planar 3R arm with links along x.
        """
        m = self.model
        if self.n != 3:
            raise InputError(
                f"analytic IK is for planar 3R arms only; this model has {self.n} joints"
            )
        offsets = [m.jointPlacements[2], m.jointPlacements[3], m.frames[self._tool_id].placement]
        for j in range(1, 4):
            if m.joints[j].shortname() != "JointModelRZ":
                raise InputError(
                    "analytic IK is for planar 3R arms with joint axes along local z; "
                    f"joint {self.joint_names[j - 1]!r} is {m.joints[j].shortname()}"
                )
        if m.frames[self._tool_id].parentJoint != 3:
            raise InputError("analytic IK needs the tool frame attached to the third joint's body")
        for placement in offsets:
            t = placement.translation
            if (
                abs(t[1]) > 1e-12
                or abs(t[2]) > 1e-12
                or not np.allclose(placement.rotation, np.eye(3))
            ):
                raise InputError("analytic IK needs each link along its joint frame's x axis")
        return np.array([p.translation[0] for p in offsets])

    def ik(self, pose: np.ndarray, elbow: str = "up") -> np.ndarray:
        """Analytic inverse kinematics of a planar 3R arm.

        Parameters
        ----------
        pose : (..., 3)
            Tool pose ``(x [m], y [m], phi [rad])`` in the arm plane.
        elbow : {"up", "down"}
            ``"up"`` takes q2 <= 0 (elbow above the base-wrist line for targets in front).

        Returns
        -------
        q : (..., 3) rad, q1 and q2 wrapped to (−π, π], q3 = phi − q1 − q2 wrapped too.

        Raises :class:`UnreachableError` when the wrist point is out of reach.
        """
        choice(elbow, ("up", "down"), "elbow")
        l1, l2, l3 = self.planar_link_lengths()
        p = as_vector_batch(pose, 3, "pose")
        x, y, phi = p[..., 0], p[..., 1], p[..., 2]
        wx = x - l3 * np.cos(phi)
        wy = y - l3 * np.sin(phi)
        with np.errstate(over="ignore"):  # a target beyond float64's square: c2 = inf, unreachable
            c2 = (wx**2 + wy**2 - l1**2 - l2**2) / (2 * l1 * l2)
        tol = 1e-12
        if np.any(np.abs(c2) > 1 + tol):
            bad = np.argwhere(np.atleast_1d(np.abs(c2) > 1 + tol))[0].tolist()
            r = np.atleast_1d(np.hypot(wx, wy))[tuple(bad)]
            raise UnreachableError(
                f"IK target {np.atleast_2d(p)[bad[0] if bad else 0].tolist()} is out of reach: "
                f"wrist at distance {r:.6g} m, reachable {abs(l1 - l2):.6g}..{l1 + l2:.6g} m"
            )
        c2 = np.clip(c2, -1.0, 1.0)
        s2 = np.sqrt(1.0 - c2**2) * (-1.0 if elbow == "up" else 1.0)
        q2 = np.arctan2(s2, c2)
        q1 = np.arctan2(wy, wx) - np.arctan2(l2 * s2, l1 + l2 * c2)
        q3 = phi - q1 - q2
        q = np.stack([q1, q2, q3], axis=-1)
        return np.angle(np.exp(1j * q))

    def _finite(
        self, out: np.ndarray, lead: tuple[int, ...], method: str, inputs: dict[str, np.ndarray]
    ) -> np.ndarray:
        notes = []
        if np.any(self._mass_scale != 1.0):
            notes.append(f"mass scale up to {float(self._mass_scale.max()):.3g}")
        if self._payload_active and self._payloads:
            notes.append(f"point masses up to {max(p[1] for p in self._payloads):.3g} kg")
        return _finite_result(out, lead, method, inputs, ", ".join(notes))

    # ------------------------------------------------------------------ fast paths
    def _plain(self, x: object) -> bool:
        """True for a float64 ``(n,)`` ndarray: the one-state case that skips reshaping.

        Finiteness is then checked on a Python sum (NaN or inf anywhere makes it non-finite);
        anything else takes the general, fully checked path.
        """
        return type(x) is np.ndarray and x.shape == self._shape and x.dtype == _F64

    def _batch(
        self, method: str, *named: tuple[object, str]
    ) -> tuple[list[np.ndarray], tuple[int, ...]]:
        """Check each ``(value, name)`` as ``(..., n)`` and broadcast them to one batch: the
        ``(B, n)`` C-contiguous arrays and the leading shape. Shapes that do not broadcast
        together (``(2, n)`` with ``(0, n)``) raise an :class:`InputError` naming every shape."""
        arrays = [as_vector_batch(x, self.n, name) for x, name in named]
        try:
            shape = np.broadcast_shapes(*(a.shape for a in arrays))
        except ValueError:
            shapes = ", ".join(f"{name} {a.shape}" for a, (_, name) in zip(arrays, named))
            raise InputError(
                f"{method}: the shapes {shapes} do not broadcast to one batch (each must be "
                f"({self.n},) or have the batch shape (..., {self.n}) of the others)"
            ) from None
        flat = [np.ascontiguousarray(np.broadcast_to(a, shape).reshape(-1, self.n)) for a in arrays]
        return flat, shape[:-1]

    # One arm is the common case of the simulator: skip the loop and the output buffer. A batch
    # goes through Pinocchio's ModelPool algorithms (one C++ call for all arms, each pool slot
    # with its own Data), about 3x faster than a Python loop of single calls from 5 arms up.
    def _pool(self) -> pin.ModelPool:
        if self._pool_cache is None:
            self._pool_cache = pin.ModelPool(self.model, self.threads)
        return self._pool_cache

    def _rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Inverse dynamics M a + C v + g for ``(B, n)`` arrays (no checks)."""
        if q.shape[0] == 1:
            return pin.rnea(self.model, self.data, q[0], v[0], a[0])[None]
        tau = pin.rneaInParallel(self.threads, self._pool(), _cols(q), _cols(v), _cols(a))
        # eigenpy returns a (1, B) result as a 1-D array: restore (n, B) before transposing.
        return np.reshape(tau, (self.n, q.shape[0])).T

    def _mass(self, q: np.ndarray) -> np.ndarray:
        if q.shape[0] == 1:
            return pin.crba(self.model, self.data, q[0])[None]
        out = np.empty((q.shape[0], self.n, self.n))
        for i in range(q.shape[0]):
            # The C++ CRBA fills only the upper triangle; Pinocchio's Python binding mirrors it
            # (make_symmetric) before returning, which the tests check.
            out[i] = pin.crba(self.model, self.data, q[i])
        return out

    def _nle(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        if q.shape[0] == 1:
            return pin.nonLinearEffects(self.model, self.data, q[0], v[0])[None]
        return self._rnea(q, v, np.zeros_like(q))

    def _aba_fn(self) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
        """:meth:`_aba` as a closure over this model's Pinocchio objects, for the simulator's
        four calls a tick: the one-arm case skips two attribute lookups and a method call
        (~0.15 µs of a 1.5 µs call). Valid while the model lives: masses and payloads change
        ``self.model`` in place."""
        if self._mimic:
            return self._aba
        model, data, aba, many = self.model, self.data, pin.aba, self._aba

        def fast_aba(q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
            if q.shape[0] == 1:
                return aba(model, data, q[0], v[0], tau[0])[None]
            return many(q, v, tau)

        return fast_aba

    def _aba_one(self) -> tuple[pin.Model, pin.Data] | None:
        """``(model, data)`` for calling ``pin.aba`` on one arm's 1-D rows directly, as the
        simulator's one-arm tick does (the ``(B, n)`` closure's row views and ``[None]`` cost
        ~0.4 µs of a ~1.5 µs call); None for a model with mimic joints, whose ABA is not
        Pinocchio's. Valid while the model lives (see :meth:`_aba_fn`)."""
        return None if self._mimic else (self.model, self.data)

    def _aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics for ``(B, n)`` arrays (no checks)."""
        if self._mimic:
            # Pinocchio's ABA does not support mimic joints; CRBA and RNEA do.
            out = np.empty_like(q)
            for i in range(q.shape[0]):
                mass = pin.crba(self.model, self.data, q[i])
                bias = pin.nonLinearEffects(self.model, self.data, q[i], v[i])
                out[i] = np.linalg.solve(mass, tau[i] - bias)
            return out
        if q.shape[0] == 1:
            return pin.aba(self.model, self.data, q[0], v[0], tau[0])[None]
        out = np.empty((self.n, q.shape[0]), order="F")
        pin.abaInParallel(self.threads, self._pool(), _cols(q), _cols(v), _cols(tau), out)
        return out.T


def load_robot(
    urdf_path: str | Path | None = None, tool_frame: str | None = None, **kwargs
) -> RobotModel:
    """Load a URDF (default: the packaged thesis arm) as a :class:`RobotModel`.

    Parameters
    ----------
    urdf_path : path, optional
        The URDF file.
    tool_frame : str, optional
        The tool frame (see :class:`RobotModel`).
    **kwargs
        Further keyword arguments of :class:`RobotModel` (``locked_joints``, ...).
    """
    return RobotModel(urdf_path, tool_frame, **kwargs)
