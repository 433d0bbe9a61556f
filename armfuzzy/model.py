"""A robot arm loaded from URDF into Pinocchio: dynamics and tool kinematics.

:class:`RobotModel` wraps one ``pinocchio.Model`` and its ``Data``. Every public method accepts
one state, shape ``(n,)``, or a batch, shape ``(..., n)``, and returns arrays with the same leading
axes. Public methods validate their arguments; the underscore methods used by the simulator take
2-D ``(batch, n)`` float arrays and skip checks.

Dynamics convention (Pinocchio's): ``M(q) a + C(q, v) v + g(q) = tau``.

Tool kinematics is expressed in the *arm plane*: the frame of the first joint at q = 0. For the
packaged arm that frame has x along world x and y along world z (up), so ``(x, y, phi)`` are the
thesis's planar tool coordinates: ``x = l1 c1 + l2 c12 + l3 c123``, ``phi = q1 + q2 + q3``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from ._validation import as_vector_batch, choice
from .errors import InputError, UnreachableError, URDFError
from .urdf import check_urdf, default_urdf_path

_F64 = np.dtype(np.float64)
_isfinite = math.isfinite


def _cols(x: np.ndarray) -> np.ndarray:
    """``(B, n)`` as the ``(n, B)`` column-major array Pinocchio's batch algorithms take (a view
    when ``x`` is C-contiguous)."""
    return np.ascontiguousarray(x).T


def _flatten(x: np.ndarray, n: int) -> tuple[np.ndarray, tuple[int, ...]]:
    lead = x.shape[:-1]
    return np.ascontiguousarray(x.reshape(-1, n)), lead


class RobotModel:
    """A URDF arm in Pinocchio.

    Parameters
    ----------
    urdf_path : path, optional
        URDF file; default: the packaged thesis arm (:func:`armfuzzy.urdf.default_urdf_path`).
    tool_frame : str, optional
        Frame whose pose is the tool pose. Default: a frame named ``"tool"`` if present, else
        the last frame of the model.

    Attributes
    ----------
    model, data : pinocchio.Model, pinocchio.Data
    n : int
        Number of actuated joints (``model.nv``).
    joint_names : list of str
    """

    def __init__(self, urdf_path: str | Path | None = None, tool_frame: str | None = None):
        path = Path(urdf_path) if urdf_path is not None else default_urdf_path()
        check_urdf(path)
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (ValueError, RuntimeError) as exc:
            raise URDFError(f"{path}: Pinocchio could not build a model: {exc}") from None
        if model.nv == 0:
            raise URDFError(f"{path}: the model has zero joints")
        if model.nq != model.nv:
            raise URDFError(f"{path}: nq = {model.nq} != nv = {model.nv}; unsupported joint types")
        self.urdf_path = path
        self.model = model
        self.data = model.createData()
        self.n = int(model.nv)
        self.joint_names = [str(name) for name in model.names[1:]]
        if tool_frame is None:
            tool_frame = "tool" if model.existFrame("tool") else str(model.frames[-1].name)
        if not model.existFrame(tool_frame):
            names = [str(f.name) for f in model.frames]
            raise InputError(f"tool frame {tool_frame!r} not in {path}; frames: {names}")
        self.tool_frame = tool_frame
        self._tool_id = model.getFrameId(tool_frame)
        self._shape = (self.n,)
        #: Threads of Pinocchio's batch algorithms (ABA, RNEA over many arms).
        self.threads = 1
        self._pool_cache: pin.ModelPool | None = None
        self._nominal_inertias = [pin.Inertia(inertia) for inertia in model.inertias]
        self._mass_scale = np.ones(self.n)
        # Arm plane: placement of joint 1's frame at q = 0 (fixed: the base does not move).
        data0 = model.createData()
        pin.forwardKinematics(model, data0, pin.neutral(model))
        self._plane = pin.SE3(data0.oMi[1])
        self._plane_rot_t = np.ascontiguousarray(self._plane.rotation.T)

    def __repr__(self) -> str:
        return f"RobotModel({str(self.urdf_path)!r}, n={self.n}, tool_frame={self.tool_frame!r})"

    # ------------------------------------------------------------------ parameters
    @property
    def link_masses(self) -> np.ndarray:
        """Current mass [kg] of each joint's body, shape ``(n,)`` (fixed links merged in)."""
        return np.array([self.model.inertias[j].mass for j in range(1, self.n + 1)])

    @property
    def mass_scale(self) -> np.ndarray:
        """Current scale of each body's inertia relative to the URDF, shape ``(n,)``."""
        return self._mass_scale.copy()

    def set_mass_scale(self, scale: float | np.ndarray) -> None:
        """Scale each body's mass (and rotational inertia with it) relative to the URDF values.

        ``scale``: scalar or ``(n,)``, > 0. The centre of mass stays where it is, so the body
        behaves as the same shape of a denser material (the payload scenario of SPEC section 4).
        Takes effect at once; no URDF reload.
        """
        s = np.broadcast_to(np.asarray(scale, dtype=float), (self.n,))
        if not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise InputError(f"mass scale must be finite and > 0, got {s}")
        if np.array_equal(s, self._mass_scale):
            return
        for j in range(1, self.n + 1):
            nominal = self._nominal_inertias[j]
            self.model.inertias[j] = pin.Inertia(
                nominal.mass * s[j - 1], nominal.lever, nominal.inertia * s[j - 1]
            )
        self._mass_scale = s.copy()
        self._pool_cache = None  # the pool holds copies of the model: rebuild with the new masses

    def copy(self) -> RobotModel:
        """An independent model (own ``pin.Model`` and ``Data``) with the same current masses."""
        other = RobotModel.__new__(RobotModel)
        other.__dict__.update(self.__dict__)
        other.model = pin.Model(self.model)
        other.data = other.model.createData()
        other._mass_scale = self._mass_scale.copy()
        other._pool_cache = None
        return other

    # ------------------------------------------------------------------ dynamics
    def mass(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q) [kg m^2] (CRBA, full symmetric): ``(..., n, n)``."""
        if self._plain(q) and _isfinite(sum(q.tolist())):
            # Pinocchio's Python crba already mirrors the upper triangle and returns a copy.
            return pin.crba(self.model, self.data, q)
        qb, lead = _flatten(as_vector_batch(q, self.n, "q"), self.n)
        return self._mass(qb).reshape(*lead, self.n, self.n)

    def coriolis(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Coriolis matrix C(q, v) with Ṁ = C + Cᵀ: ``(..., n, n)``."""
        qb, vb, lead = self._two(q, v, "v")
        out = np.empty((qb.shape[0], self.n, self.n))
        for i in range(qb.shape[0]):
            out[i] = pin.computeCoriolisMatrix(self.model, self.data, qb[i], vb[i])
        return out.reshape(*lead, self.n, self.n)

    def nle(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Nonlinear effects C(q, v) v + g(q) [N m] (RNEA with a = 0): ``(..., n)``."""
        if self._plain(q) and self._plain(v) and _isfinite(sum(q.tolist()) + sum(v.tolist())):
            return pin.nonLinearEffects(self.model, self.data, q, v)
        qb, vb, lead = self._two(q, v, "v")
        return self._nle(qb, vb).reshape(*lead, self.n)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torque g(q) [N m]: ``(..., n)``."""
        if self._plain(q) and _isfinite(sum(q.tolist())):
            return pin.computeGeneralizedGravity(self.model, self.data, q)
        qb, lead = _flatten(as_vector_batch(q, self.n, "q"), self.n)
        out = np.empty_like(qb)
        for i in range(qb.shape[0]):
            out[i] = pin.computeGeneralizedGravity(self.model, self.data, qb[i])
        return out.reshape(*lead, self.n)

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Joint acceleration a [rad/s^2] = M⁻¹(tau − C v − g) by ABA: ``(..., n)``."""
        if (
            self._plain(q)
            and self._plain(v)
            and self._plain(tau)
            and _isfinite(sum(q.tolist()) + sum(v.tolist()) + sum(tau.tolist()))
        ):
            return pin.aba(self.model, self.data, q, v, tau)
        qb, vb, lead = self._two(q, v, "v")
        taub = np.ascontiguousarray(
            np.broadcast_to(as_vector_batch(tau, self.n, "tau"), (*lead, self.n)).reshape(
                -1, self.n
            )
        )
        return self._aba(qb, vb, taub).reshape(*lead, self.n)

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Joint torque tau [N m] = M a + C v + g by RNEA: ``(..., n)``."""
        qb, vb, lead = self._two(q, v, "v")
        ab = np.broadcast_to(as_vector_batch(a, self.n, "a"), (*lead, self.n)).reshape(-1, self.n)
        out = np.empty_like(qb)
        for i in range(qb.shape[0]):
            out[i] = pin.rnea(self.model, self.data, qb[i], vb[i], ab[i])
        return out.reshape(*lead, self.n)

    def energy(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Total mechanical energy [J], kinetic ½ vᵀ M v plus gravity potential: ``(...)``."""
        qb, vb, lead = self._two(q, v, "v")
        out = np.empty(qb.shape[0])
        for i in range(qb.shape[0]):
            kin = pin.computeKineticEnergy(self.model, self.data, qb[i], vb[i])
            out[i] = kin + pin.computePotentialEnergy(self.model, self.data, qb[i])
        return out.reshape(lead)

    # ------------------------------------------------------------------ kinematics
    def fk(self, q: np.ndarray) -> np.ndarray:
        """Planar tool pose ``(x [m], y [m], phi [rad])`` in the arm plane: ``(..., 3)``.

        ``phi`` is the angle of the tool frame's x axis in the plane, wrapped to (−π, π].
        """
        qb, lead = _flatten(as_vector_batch(q, self.n, "q"), self.n)
        out = np.empty((qb.shape[0], 3))
        for i in range(qb.shape[0]):
            pin.framesForwardKinematics(self.model, self.data, qb[i])
            pose = self._plane.actInv(self.data.oMf[self._tool_id])
            out[i, :2] = pose.translation[:2]
            out[i, 2] = np.arctan2(pose.rotation[1, 0], pose.rotation[0, 0])
        return out.reshape(*lead, 3)

    def tool_position(self, q: np.ndarray) -> np.ndarray:
        """Tool frame origin in the world frame [m]: ``(..., 3)``."""
        qb, lead = _flatten(as_vector_batch(q, self.n, "q"), self.n)
        out = np.empty((qb.shape[0], 3))
        for i in range(qb.shape[0]):
            pin.framesForwardKinematics(self.model, self.data, qb[i])
            out[i] = self.data.oMf[self._tool_id].translation
        return out.reshape(*lead, 3)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Jacobian of the planar tool pose ``(x, y, phi)`` w.r.t. q: ``(..., 3, n)``.

        For the 3R arm its determinant is ``l1 l2 sin(q2)``: singular at q2 = 0 or π.
        """
        qb, lead = _flatten(as_vector_batch(q, self.n, "q"), self.n)
        out = np.empty((qb.shape[0], 3, self.n))
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for i in range(qb.shape[0]):
            jac = pin.computeFrameJacobian(self.model, self.data, qb[i], self._tool_id, frame)
            lin = self._plane_rot_t @ jac[:3]
            ang = self._plane_rot_t @ jac[3:]
            out[i, :2] = lin[:2]
            out[i, 2] = ang[2]
        return out.reshape(*lead, 3, self.n)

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
        c2 = (wx**2 + wy**2 - l1**2 - l2**2) / (2 * l1 * l2)
        tol = 1e-12
        if np.any(np.abs(c2) > 1 + tol):
            bad = np.argwhere(np.atleast_1d(np.abs(c2) > 1 + tol))[0].tolist()
            r = np.sqrt(np.atleast_1d(wx**2 + wy**2))[tuple(bad)]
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

    # ------------------------------------------------------------------ fast paths
    def _plain(self, x: object) -> bool:
        """True for a float64 ``(n,)`` ndarray: the one-state case that skips reshaping.

        Finiteness is then checked on a Python sum (NaN or inf anywhere makes it non-finite);
        anything else takes the general, fully checked path.
        """
        return type(x) is np.ndarray and x.shape == self._shape and x.dtype == _F64

    def _two(self, q, v, vname: str):
        qa = as_vector_batch(q, self.n, "q")
        va = as_vector_batch(v, self.n, vname)
        try:
            shape = np.broadcast_shapes(qa.shape, va.shape)
        except ValueError:
            raise InputError(f"q shape {qa.shape} and {vname} shape {va.shape} differ") from None
        lead = shape[:-1]
        qb = np.ascontiguousarray(np.broadcast_to(qa, shape).reshape(-1, self.n))
        vb = np.ascontiguousarray(np.broadcast_to(va, shape).reshape(-1, self.n))
        return qb, vb, lead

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
        return pin.rneaInParallel(self.threads, self._pool(), _cols(q), _cols(v), _cols(a)).T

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

    def _aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics for ``(B, n)`` arrays (no checks)."""
        if q.shape[0] == 1:
            return pin.aba(self.model, self.data, q[0], v[0], tau[0])[None]
        out = np.empty((self.n, q.shape[0]), order="F")
        pin.abaInParallel(self.threads, self._pool(), _cols(q), _cols(v), _cols(tau), out)
        return out.T


def load_robot(urdf_path: str | Path | None = None, tool_frame: str | None = None) -> RobotModel:
    """Load a URDF (default: the packaged thesis arm) as a :class:`RobotModel`."""
    return RobotModel(urdf_path, tool_frame)
