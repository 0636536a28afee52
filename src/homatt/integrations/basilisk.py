"""homatt's laws as Basilisk flight software: a compiled ``NumbaModel`` from attitude guidance to torque.

Basilisk (``pip install 'homatt[basilisk]'``, the ``bsk`` package) runs spacecraft dynamics in
C++ and flight software as modules exchanging messages.  :class:`AttitudeControl` is such a
module for any homatt controller (u_hom, u_fxt, the implicit laws, u_1, u_2, Lee's, a user's):

* in: ``guidInMsg`` (``AttGuidMsg`` of ``attTrackingError``), ``vehConfigInMsg``
  (``VehicleConfigMsg``: the inertia ``ISCPntB_B`` about the centre of mass, read every period),
  optionally ``attRefInMsg`` (``AttRefMsg``: the reference ``sigma_RN``; without it the
  reference frame serves as the inertial frame, exact for laws that commute with rotations,
  checked at ``Reset``), optionally ``rwParamsInMsg`` and ``rwSpeedsInMsg`` (reaction wheel
  axes, spin inertias and speeds: the wheels' momentum enters the gyroscopic term, as in
  ``mrpFeedback``);
* out: ``cmdTorqueOutMsg`` (``CmdTorqueBodyMsg``): the torque on the body, body frame, which is
  Basilisk's sign (``extForceTorque.cmdTorqueInMsg`` applies it; ``rwMotorTorque`` maps it onto
  wheel motor torques).

The mapping onto homatt's convention (derived in ``docs/basilisk.md``): ``[RB] = C(sigma_BR)^T``
(:func:`homatt.so3.mrp_to_matrix`), ``R_d = C(sigma_RN)^T`` (or ``I``), ``R = R_d [RB]``,
``omega = omega_BR_B + omega_RN_B``, ``omega_d = [RB] omega_RN_B``, ``domega_d = [RB]
domega_RN_B``; then homatt's own compiled period (:func:`homatt.loop.tracker.tracker_step`: error map,
law, eq. (23) torque law), plus ``omega x G_s h_s`` with the wheel momenta
``h_s,i = J_s,i (Omega_i + g_i . omega)``, then per-axis saturation.  ``theta_e = Log(R R_d^T)``
always has ``|theta_e| <= pi``: Basilisk's MRP shadow-set switch at ``|sigma_BR| = 1`` is the
paper's jump ``theta_e -> -theta_e`` at ``|theta_e| = pi``.

The module's ``UpdateStateImpl`` is compiled by Basilisk into a C function (``cfunc``) that
Basilisk's C++ task calls directly; the controller's parameter record and the work arrays are
bound to it as pointers (not compile-time constants), so one compiled module serves every design
of a controller type.  :class:`ReferenceGenerator` is the same for a homatt reference: it writes
``AttRefMsg`` from any compiled :class:`homatt.loop.trajectories.Reference`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..studies.saved_designs import SavedIntegralDesign, flown_controller
from ..studies.slew_plan import PlannedSlew
from .._jit import jit
from ..controllers.base import MEMORY, Controller
from ..controllers.python import PythonController
from ..loop.plant import validate_inertia
from ..loop.tracker import AttitudeTracker, add_wheel_momentum, tracker_step, validate_torque_limit
from ..loop.trajectories import ConstantAttitude, Reference, reference_at
from ..so3 import exp, mrp_to_matrix_into, matrix_to_mrp_into

try:  # Basilisk is an optional extra; the compiled kernels below do not need it
    from Basilisk.architecture import messaging as _messaging
    from Basilisk.architecture.numbaModel import NumbaModel as _NumbaModel
except ImportError:  # pragma: no cover - exercised only without the extra
    _messaging = None
    _NumbaModel = None

__all__ = ["AttitudeControl", "ReferenceGenerator", "guidance_to_state_into", "guidance_torque",
           "BasiliskWorkspace", "INSTALL_HINT"]

INSTALL_HINT = "homatt.integrations.basilisk needs Basilisk: pip install 'homatt[basilisk]'"


class BasiliskWorkspace(NamedTuple):
    """Arrays the compiled module works in (bound to it by pointer; see module doc)."""

    memory: np.ndarray  # (MEMORY,) the law's, NaN at Reset
    R: np.ndarray  # (3, 3) body to inertial
    Rd: np.ndarray  # (3, 3) reference
    RB: np.ndarray  # (3, 3) [RB]
    Re: np.ndarray  # (3, 3) scratch
    J: np.ndarray  # (3, 3) inertia from vehConfigInMsg
    w: np.ndarray  # (3,) body rate
    wd: np.ndarray  # (3,) reference rate (reference frame)
    dwd: np.ndarray  # (3,)
    M: np.ndarray  # (3,) torque
    u: np.ndarray  # (3,) virtual control
    xi: np.ndarray  # (6,) [theta_e; omega_e]
    limit: np.ndarray  # (3,) per-axis torque limit
    no_limit: np.ndarray  # (3,) inf
    last: np.ndarray  # (2,) the law's Lyapunov value, |xi| of the last period


def new_workspace(torque_limit) -> BasiliskWorkspace:
    z3 = lambda: np.zeros((3, 3))  # noqa: E731
    return BasiliskWorkspace(np.full(MEMORY, math.nan), z3(), z3(), z3(), z3(), z3(), np.zeros(3), np.zeros(3),
                             np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(6),
                             validate_torque_limit(torque_limit), np.full(3, math.inf), np.full(2, math.nan))


@jit
def guidance_to_state_into(sigma_BR, omega_BR_B, omega_RN_B, domega_RN_B, sigma_RN, inertial, R, w, Rd, wd, dwd,
                           RB):
    """Basilisk's attitude guidance -> homatt's ``(R, omega, R_d, omega_d, domega_d)`` (see
    module doc and ``docs/basilisk.md``).  ``inertial``: use ``sigma_RN`` for the inertial frame
    (else the reference frame is the inertial frame, ``R_d = I``).  ``RB``: left holding [RB]."""
    mrp_to_matrix_into(sigma_BR[0], sigma_BR[1], sigma_BR[2], RB)
    if inertial:
        mrp_to_matrix_into(sigma_RN[0], sigma_RN[1], sigma_RN[2], Rd)
        for a in range(3):
            for b in range(3):
                R[a, b] = Rd[a, 0] * RB[0, b] + Rd[a, 1] * RB[1, b] + Rd[a, 2] * RB[2, b]
    else:
        for a in range(3):
            for b in range(3):
                Rd[a, b] = 1.0 if a == b else 0.0
                R[a, b] = RB[a, b]
    for a in range(3):
        w[a] = omega_BR_B[a] + omega_RN_B[a]
        wd[a] = RB[a, 0] * omega_RN_B[0] + RB[a, 1] * omega_RN_B[1] + RB[a, 2] * omega_RN_B[2]
        dwd[a] = RB[a, 0] * domega_RN_B[0] + RB[a, 1] * domega_RN_B[1] + RB[a, 2] * domega_RN_B[2]


@jit
def guidance_torque(controller, ws, sigma_BR, omega_BR_B, omega_RN_B, domega_RN_B, sigma_RN, inertial, inertia9,
                    gs, js, speeds, n_wheels, out):
    """One control period of :class:`AttitudeControl`: ``out (3,) <-`` the body torque.

    ``inertia9``: ``ISCPntB_B`` row-major; ``gs``, ``js``, ``speeds``: Basilisk's
    ``GsMatrix_B`` (axis after axis), ``JsList`` and ``wheelSpeeds`` of ``n_wheels`` wheels."""
    for a in range(3):
        for b in range(3):
            ws.J[a, b] = inertia9[3 * a + b]
    guidance_to_state_into(sigma_BR, omega_BR_B, omega_RN_B, domega_RN_B, sigma_RN, inertial, ws.R, ws.w, ws.Rd,
                           ws.wd, ws.dwd, ws.RB)
    V = tracker_step(controller, ws.memory, ws.J, ws.no_limit, ws.R, ws.w, ws.Rd, ws.wd, ws.dwd, ws.M, ws.xi, ws.u,
                     ws.Re)
    # wheel momentum: the body's angular momentum is J omega + G_s h_s, so the gyroscopic term of
    # eq. (23) becomes omega x (J omega + G_s h_s)
    h0 = h1 = h2 = 0.0
    w0, w1, w2 = ws.w[0], ws.w[1], ws.w[2]
    for i in range(n_wheels):
        g0, g1, g2 = gs[3 * i], gs[3 * i + 1], gs[3 * i + 2]
        hs = js[i] * (speeds[i] + g0 * w0 + g1 * w1 + g2 * w2)
        h0 += g0 * hs
        h1 += g1 * hs
        h2 += g2 * hs
    add_wheel_momentum(ws.M, ws.w, h0, h1, h2, ws.limit)
    for a in range(3):
        out[a] = ws.M[a]
    ws.last[0] = V
    n = 0.0
    for j in range(6):
        n += ws.xi[j] * ws.xi[j]
    ws.last[1] = math.sqrt(n)


@jit
def reference_message(record, t, Rd, wd, dwd, sigma_RN, omega_RN_N, domega_RN_N):
    """``AttRefMsg`` fields of a homatt reference at ``t``: ``sigma_RN`` of ``[NR] = R_d``,
    ``omega_RN_N = R_d omega_d``, ``domega_RN_N = R_d domega_d`` (the inertial derivative of
    ``R_d omega_d`` is ``R_d domega_d``, since ``omega_d x omega_d = 0``)."""
    ok = reference_at(record, t, Rd, wd, dwd)
    matrix_to_mrp_into(Rd, sigma_RN)
    for a in range(3):
        omega_RN_N[a] = Rd[a, 0] * wd[0] + Rd[a, 1] * wd[1] + Rd[a, 2] * wd[2]
        domega_RN_N[a] = Rd[a, 0] * dwd[0] + Rd[a, 1] * dwd[1] + Rd[a, 2] * dwd[2]
    return ok


@jit
def _reference_into(record, ws, nanos, sigma_RN, omega_RN_N, domega_RN_N):
    reference_message(record, nanos * 1e-9, ws.Rd, ws.wd, ws.dwd, sigma_RN, omega_RN_N, domega_RN_N)


# ---------------------------------------------------------------------------------------- binding
def _flatten_record(value, add_array, scalars, classes, where, prefix="_homatt_cls_"):
    """Python source that rebuilds ``value`` (a NamedTuple of arrays, numbers and NamedTuples)
    inside the compiled wrapper from bound pointers ``allPtrs`` and the scalar array ``_hs``."""
    if isinstance(value, tuple) and hasattr(value, "_fields"):
        j = len(classes)
        classes.append(type(value))
        inner = ", ".join(_flatten_record(v, add_array, scalars, classes, f"{where}.{f}", prefix)
                          for f, v in zip(value._fields, value))
        return f"{prefix}{j}({inner})"
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "biuf" or value.ndim == 0:
            raise TypeError(f"{where}: arrays of numbers only can be bound into Basilisk, got {value.dtype} "
                            f"of shape {value.shape}")
        return add_array(value)
    if isinstance(value, (bool, np.bool_)):
        scalars.append(1.0 if value else 0.0)
        return f"(_hs[{len(scalars) - 1}] != 0.0)"
    if isinstance(value, (int, np.integer)):
        if abs(int(value)) > 2 ** 53:
            raise TypeError(f"{where}: integer {value} is too large to bind")
        scalars.append(float(value))
        return f"np.int64(_hs[{len(scalars) - 1}])"
    if isinstance(value, (float, np.floating)):
        scalars.append(float(value))
        return f"_hs[{len(scalars) - 1}]"
    raise TypeError(f"{where}: a {type(value).__name__} cannot run inside Basilisk's compiled module "
                    "(records of arrays and numbers only; Python callbacks need homatt's own simulator)")


class _Bindings:
    """Binds NamedTuple records to parameters of a NumbaModel's ``UpdateStateImpl`` by pointer."""

    def _bind_record(self, name, value, ctx):
        keep = self.__dict__.setdefault("_homatt_keep", {})[name] = []  # rebound at every Reset
        arrays = []

        def add_array(a):
            a = np.ascontiguousarray(a)
            keep.append(a)
            k = ctx.userIdx
            self.addUserPointer(a.ctypes.data)
            ctx.userIdx += 1
            ctx.g[f"_homatt_dt_{name}_{k}"] = a.dtype
            arrays.append(f"{a.dtype}{a.shape}")
            return f"nb.carray(allPtrs[_USER_BASE + {k}], {tuple(a.shape)!r}, _homatt_dt_{name}_{k})"

        scalars, classes = [], []
        source = _flatten_record(value, add_array, scalars, classes, name, f"_homatt_cls_{name}_")
        hs = np.array(scalars + [0.0], dtype=np.float64)
        keep.append(hs)
        k = ctx.userIdx
        self.addUserPointer(hs.ctypes.data)
        ctx.userIdx += 1
        for j, cls in enumerate(classes):
            ctx.g[f"_homatt_cls_{name}_{j}"] = cls
        # the comment makes Basilisk's fingerprint of the wrapper (its source text) name the record
        # classes and array types, so two record types never share one compiled function
        names = ", ".join(f"{c.__module__}.{c.__qualname__}" for c in classes)
        ctx.preLines.append(f"    # {name}: {names}; arrays {', '.join(arrays)}")
        ctx.preLines.append(f"    _hs = nb.carray(allPtrs[_USER_BASE + {k}], {len(hs)}, np.float64)")
        ctx.preLines.append(f"    {name} = {source}")


def _require_basilisk():
    if _NumbaModel is None:
        raise ImportError(INSTALL_HINT)


def _invariant_law(controller: Controller, inertia, seed: int = 0) -> bool:
    """True if the body torque does not depend on the choice of inertial frame: the tracker's
    torque for ``(R, R_d)`` and for ``(Q R, Q R_d)`` agree (to 1e-9 relative) for random states,
    references and rotations Q.  True for every law with isotropic gains (u_hom and u_fxt with
    ``K1 = k1 I``, u_1, u_2, Lee's); False for e.g. ``K1 = diag(12, 1, 1)``."""
    rng = np.random.default_rng(seed)
    worst, scale = 0.0, 1e-300
    for _ in range(12):
        R, Rd, Q = exp(rng.normal(size=(3, 3)))
        w, wd, dwd = rng.normal(size=(3, 3)) * 0.5
        torques = []
        for A in (np.eye(3), Q):
            tracker = AttitudeTracker(controller, inertia, ConstantAttitude())
            torques.append(tracker.step_with_reference(A @ R, w, A @ Rd, wd, dwd).torque)
        worst = max(worst, float(np.abs(torques[0] - torques[1]).max()))
        scale = max(scale, float(np.abs(torques[0]).max()))
    return worst <= 1e-9 * max(scale, 1e-12)


if _NumbaModel is not None:
    _Base = type("_Base", (_Bindings, _NumbaModel), {})
else:  # pragma: no cover
    _Base = object


class AttitudeControl(_Base):
    """A Basilisk flight-software module running a homatt controller, compiled (see module doc).

    Parameters
    ----------
    controller : Controller
        Any :class:`homatt.controllers.base.Controller` whose record holds arrays and numbers.
    torque_limit : float or (3,), optional
        Per-axis limit of the commanded body torque, N m (scalar or 3; default: none).  With
        reaction wheels Basilisk's wheel model enforces the wheels' own limits as well.

    Notes
    -----
    Messages: ``guidInMsg``, ``vehConfigInMsg`` (required), ``attRefInMsg``, ``rwParamsInMsg``,
    ``rwSpeedsInMsg`` (optional), ``cmdTorqueOutMsg``.  After a period, :attr:`lyapunov_value`
    and :attr:`error_norm` hold the law's Lyapunov value and ``|xi|``.
    """

    def __init__(self, controller: Controller, torque_limit=None):
        _require_basilisk()
        if not isinstance(controller, Controller):
            raise TypeError(f"controller must be a homatt Controller, got {type(controller).__name__}")

        if isinstance(controller, PythonController):
            raise TypeError("a PythonController calls Python every period, which Basilisk's compiled module cannot: "
                            "write the law as a compiled record (docs/architecture.md) or call AttitudeTracker "
                            "from a plain SysModel")
        super().__init__()
        self.controller = controller
        self._record = controller.record()
        _flatten_record(self._record, lambda a: "", [], [], "controller")  # refuse unbindable records now
        self._ws = new_workspace(torque_limit)
        self.guidInMsg = _messaging.AttGuidMsgReader()
        self.vehConfigInMsg = _messaging.VehicleConfigMsgReader()
        self.attRefInMsg = _messaging.AttRefMsgReader()
        self.rwParamsInMsg = _messaging.RWArrayConfigMsgReader()
        self.rwSpeedsInMsg = _messaging.RWSpeedMsgReader()
        self.cmdTorqueOutMsg = _messaging.CmdTorqueBodyMsg()
        self._invariant = None

    @classmethod
    def from_design(cls, saved, control_period: float | None = None) -> "AttitudeControl":
        """The module flying a saved design (what :func:`homatt.load_design` returns): the controller
        its guarantee is for at ``control_period`` (:func:`~homatt.studies.saved_designs.flown_controller`:
        the practical guarantee's digital law at its own period) and the design's torque limit (an
        integral design's, when it was made for a vehicle).  A plan's profile comes from
        :class:`ReferenceGenerator` of ``saved.reference``."""
        controller = flown_controller(saved, control_period)
        if isinstance(saved, SavedIntegralDesign):
            limit = saved.torque_limit
        else:
            limit = (saved.design if isinstance(saved, PlannedSlew) else saved).specs.torque_limit
        return cls(controller, limit)

    @property
    def lyapunov_value(self) -> float:
        """The law's Lyapunov value at the last period's xi (NaN if it has none)."""
        return float(self._ws.last[0])

    @property
    def error_norm(self) -> float:
        """``|xi|`` of the last period."""
        return float(self._ws.last[1])

    def _nbmClassifyParam(self, pName, ctx):
        if pName == "controllerRecord":
            return self._bind_record(pName, self._record, ctx)
        if pName == "workspace":
            return self._bind_record(pName, self._ws, ctx)
        return super()._nbmClassifyParam(pName, ctx)

    def Reset(self, CurrentSimNanos=0):
        """Basilisk's Reset: checks the messages and the frame choice, clears the law's memory, binds and compiles."""
        for name in ("guidInMsg", "vehConfigInMsg"):
            if not getattr(self, name).isLinked():
                raise RuntimeError(f"{self.ModelTag or 'AttitudeControl'}: {name} is not subscribed "
                                   f"(call {name}.subscribeTo(...) before InitializeSimulation)")
        J = np.array(self.vehConfigInMsg().ISCPntB_B, dtype=np.float64).reshape(3, 3)

        try:
            validate_inertia(J)
        except ValueError as exc:
            raise ValueError(f"vehConfigInMsg.ISCPntB_B is not an inertia matrix ({exc}); got {J.tolist()}") from None
        if self.rwParamsInMsg.isLinked() != self.rwSpeedsInMsg.isLinked():
            raise RuntimeError("rwParamsInMsg and rwSpeedsInMsg must be subscribed together (or neither)")
        if not self.attRefInMsg.isLinked():
            if self._invariant is None:  # once per module: it depends on the law, not on the run
                self._invariant = _invariant_law(self.controller, J)
            if not self._invariant:
                raise RuntimeError(f"{self.controller.name}'s law does not commute with rotations (e.g. anisotropic "
                                   "gains), so the frame of theta_e matters: subscribe attRefInMsg to the reference "
                                   "(AttRefMsg) so xi is formed in the inertial frame")
        self._ws.memory[:] = math.nan
        self._ws.last[:] = math.nan
        super().Reset(CurrentSimNanos)

    @staticmethod
    def UpdateStateImpl(guidInMsgPayload, vehConfigInMsgPayload, attRefInMsgPayload, attRefInMsgIsLinked,
                        rwParamsInMsgPayload, rwParamsInMsgIsLinked, rwSpeedsInMsgPayload, rwSpeedsInMsgIsLinked,
                        cmdTorqueOutMsgPayload, controllerRecord, workspace):
        # IsLinked flags declared so the optional messages may stay unsubscribed (Reset checks that
        # the two wheel messages come together)
        n_wheels = rwParamsInMsgPayload.numRW if rwParamsInMsgIsLinked else 0
        guidance_torque(controllerRecord, workspace, guidInMsgPayload.sigma_BR, guidInMsgPayload.omega_BR_B,
                        guidInMsgPayload.omega_RN_B, guidInMsgPayload.domega_RN_B, attRefInMsgPayload.sigma_RN,
                        attRefInMsgIsLinked, vehConfigInMsgPayload.ISCPntB_B, rwParamsInMsgPayload.GsMatrix_B,
                        rwParamsInMsgPayload.JsList, rwSpeedsInMsgPayload.wheelSpeeds, n_wheels,
                        cmdTorqueOutMsgPayload.torqueRequestBody)


class ReferenceGenerator(_Base):
    """A Basilisk module writing ``attRefOutMsg`` (``AttRefMsg``) from a homatt reference with a
    compiled record (constant attitude, polynomial rate, the paper's reference, an integrated
    reference), at the task's times: ``sigma_RN`` of ``R_d(t)``, ``omega_RN_N = R_d omega_d``,
    ``domega_RN_N = R_d domega_d``."""

    def __init__(self, reference: Reference):
        _require_basilisk()
        if not isinstance(reference, Reference) or reference.record() is None:
            raise TypeError("reference must be a homatt Reference with a compiled record (see homatt.loop.trajectories)")
        super().__init__()
        self.reference = reference
        self._record = reference.record()
        self._ws = new_workspace(None)
        self.attRefOutMsg = _messaging.AttRefMsg()

    def _nbmClassifyParam(self, pName, ctx):
        if pName == "referenceRecord":
            return self._bind_record(pName, self._record, ctx)
        if pName == "workspace":
            return self._bind_record(pName, self._ws, ctx)
        return super()._nbmClassifyParam(pName, ctx)

    @staticmethod
    def UpdateStateImpl(CurrentSimNanos, attRefOutMsgPayload, referenceRecord, workspace):
        _reference_into(referenceRecord, workspace, CurrentSimNanos, attRefOutMsgPayload.sigma_RN,
                        attRefOutMsgPayload.omega_RN_N, attRefOutMsgPayload.domega_RN_N)
