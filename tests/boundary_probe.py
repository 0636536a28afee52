"""Probe of homatt's public boundary: hundreds of bad or edge-case calls, each classified.

    python tests/boundary_probe.py [--list] [--timeout 30]

Every case is either *bad* (homatt must raise ValueError, TypeError or one of its own errors,
with a message naming the argument) or *edge* (homatt must return a correct, finite result).
Outcomes:

* ``clear``    -- a bad call raised a clear error naming what was wrong;
* ``handled``  -- an edge call returned a result that passed its check;
* ``silent``   -- a bad call returned, or an edge call returned NaN/inf or a wrong value;
* ``obscure``  -- an exception of another type, or a message that does not name the problem;
* ``hang``     -- no answer within the timeout (the worker process is killed and restarted).

The cases run in worker processes (one per core, each a contiguous share of the cases, one case
after another); the parent enforces the timeout per case.
"""

from __future__ import annotations

import json
import math
import os
import select
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CASES: list = []  # (name, kind, function, keyword or check)


def bad(name, fn, keyword):
    """A call that must fail clearly; ``keyword``: a word the message must contain."""
    CASES.append((name, "bad", fn, keyword))


def edge(name, fn, check=None):
    """A call that must return a correct result (``check(result) -> bool``; default: finite)."""
    CASES.append((name, "edge", fn, check))


def _optional_group(name: str, exc: ImportError) -> None:
    """An optional extra is missing: its probe group is dropped, except in CI (HOMATT_NO_SKIP=1),
    where a dropped group is an error."""
    import os

    if os.environ.get("HOMATT_NO_SKIP") == "1":
        raise RuntimeError(f"probe group {name!r} dropped in CI: {exc}") from exc


# ============================================================================ the cases
def _build():
    import numpy as np

    import homatt
    from homatt import so3
    from homatt.experiments import constants as C

    nan3 = np.array([np.nan, 0.0, 0.0])
    inf3 = np.array([np.inf, 0.0, 0.0])
    R_ok = so3.exp(np.array([0.3, -0.2, 0.1]))
    nonrot = [("2I", 2 * np.eye(3)), ("reflection", np.diag([1.0, 1.0, -1.0])), ("zeros", np.zeros((3, 3))),
              ("nan", np.full((3, 3), np.nan)), ("inf", np.full((3, 3), np.inf)), ("shear", np.array([[1, 0.1, 0], [0, 1, 0], [0, 0, 1.0]]))]
    bad_vectors = [("nan", nan3, "NaN"), ("inf", inf3, "NaN"), ("shape4", np.zeros(4), "shape"), ("shape32", np.zeros((3, 2)), "shape"),
                   ("string", "abc", "array"), ("None", None, "array"), ("complex", np.array([1j, 0, 0]), "real"),
                   ("strings", ["a", "b", "c"], "array"), ("scalar", 1.0, "shape"), ("empty", np.zeros((0,)), "shape")]
    bad_matrices = [("shape22", np.eye(2), "shape"), ("shape34", np.zeros((3, 4)), "shape"), ("string", "I", "array"),
                    ("None", None, "array"), ("vector", np.zeros(3), "shape")] + [(n, m, "rotation" if n not in ("nan", "inf") else "NaN") for n, m in nonrot]

    # ---- so3
    for fn_name in ("exp", "right_jacobian", "right_jacobian_inv", "hat"):
        fn = getattr(so3, fn_name)
        for label, value, kw in bad_vectors:
            bad(f"so3.{fn_name}({label})", lambda fn=fn, value=value: fn(value), kw)
    for fn_name in ("log", "matrix_to_quaternion", "validate_rotation", "to_scipy"):
        fn = getattr(so3, fn_name)
        if fn_name == "matrix_to_quaternion":
            fn = lambda R, fn=fn: fn(R, order="xyzw")  # noqa: E731
        for label, value, kw in bad_matrices:
            bad(f"so3.{fn_name}({label})", lambda fn=fn, value=value: fn(value), kw)
    bad("so3.vee(shape)", lambda: so3.vee(np.zeros(3)), "shape")
    bad("so3.quaternion_to_matrix(zero)", lambda: so3.quaternion_to_matrix(np.zeros(4), order="xyzw"), "zero")
    bad("so3.quaternion_to_matrix(nan)", lambda: so3.quaternion_to_matrix([np.nan, 0, 0, 1], order="xyzw"), "NaN")
    bad("so3.quaternion_to_matrix(shape3)", lambda: so3.quaternion_to_matrix(np.zeros(3), order="xyzw"), "shape")
    bad("so3.from_scipy(array)", lambda: so3.from_scipy(np.eye(3)), "Rotation")
    bad("so3.right_jacobian_inv(2pi)", lambda: so3.right_jacobian_inv([2 * np.pi, 0, 0]), "singular")
    bad("so3.right_jacobian_inv(7)", lambda: so3.right_jacobian_inv([7.0, 0, 0]), "singular")
    edge("so3.exp(1e300)", lambda: so3.exp([1e300, 0, 0]), lambda R: np.allclose(R.T @ R, np.eye(3)) and abs(np.linalg.det(R) - 1) < 1e-12)
    edge("so3.exp(1e-300)", lambda: so3.exp([1e-300, 0, 0]), lambda R: np.allclose(R, np.eye(3), atol=0, rtol=0) or (np.abs(R - np.eye(3)).max() <= 1e-300))
    edge("so3.exp(batch 2x3x3)", lambda: so3.exp(np.ones((2, 3, 3))), lambda R: R.shape == (2, 3, 3, 3))
    edge("so3.log(pi rotation)", lambda: so3.log(np.diag([1.0, -1.0, -1.0])), lambda t: abs(np.linalg.norm(t) - np.pi) < 1e-15)
    edge("so3.log(I)", lambda: so3.log(np.eye(3)), lambda t: np.array_equal(t, np.zeros(3)))
    edge("so3.log(tiny defect)", lambda: so3.log(R_ok + 1e-9), lambda t: np.allclose(so3.exp(t), R_ok, atol=1e-8))
    edge("so3.right_jacobian_inv(pi)", lambda: so3.right_jacobian_inv([np.pi, 0, 0]))
    edge("so3.right_jacobian_inv(6.28)", lambda: so3.right_jacobian_inv([6.28, 0, 0]))
    edge("so3.validate_rotation(float32)", lambda: so3.validate_rotation(np.eye(3, dtype=np.float32)), lambda R: R.dtype == np.float64)
    edge("so3.validate_rotation(list)", lambda: so3.validate_rotation(np.eye(3).tolist()))
    edge("so3.quaternion_to_matrix(unnormalised)", lambda: so3.quaternion_to_matrix([0, 0, 0, 2.0], order="xyzw"), lambda R: np.allclose(R, np.eye(3)))

    # ---- homogeneous
    G = np.diag([4 / 3] * 3 + [1.0] * 3)
    d = homatt.design_attitude(C.MU, C.K1, C.K2, C.EPSILON)
    norm = d.norm
    for label, Gbad, kw in [("hurwitz", -np.eye(6), "anti-Hurwitz"), ("singular", np.zeros((6, 6)), "anti-Hurwitz"),
                            ("nan", np.full((6, 6), np.nan), "NaN"), ("shape", np.ones((6, 5)), "square"),
                            ("string", "G", "array"), ("empty", np.zeros((0, 0)), "square"), ("None", None, "array")]:
        bad(f"Dilation({label})", lambda Gbad=Gbad: homatt.Dilation(Gbad), kw)
    for label, Pbad, kw in [("indefinite", -np.eye(6), "positive definite"), ("nonsymmetric", np.eye(6) + np.triu(np.ones((6, 6)), 1), "symmetric"),
                            ("shape", np.eye(5), "shape"), ("nan", np.full((6, 6), np.nan), "NaN"),
                            ("not monotone", np.block([[np.eye(3), 0.99 * np.eye(3)], [0.99 * np.eye(3), np.eye(3)]]) * [[1]] , "monotone")]:
        bad(f"HomogeneousNorm(P {label})", lambda Pbad=Pbad: homatt.HomogeneousNorm(G, Pbad), kw)
    for method in ("__call__", "log_norm", "project", "gradient"):
        fn = getattr(norm, method)
        for label, value, kw in [("nan", np.full(6, np.nan), "NaN"), ("inf", np.full(6, np.inf), "NaN"), ("shape", np.zeros(5), "shape"),
                                 ("string", "x", "array"), ("None", None, "array"), ("complex", np.ones(6) * 1j, "real")]:
            bad(f"norm.{method}({label})", lambda fn=fn, value=value: fn(value), kw)
    bad("norm.project(0)", lambda: norm.project(np.zeros(6)), "x = 0")
    bad("norm.gradient(0)", lambda: norm.gradient(np.zeros(6)), "x = 0")
    bad("norm.dilate(nan, x)", lambda: norm.dilate(np.nan, np.ones(6)), "NaN")
    bad("norm.dilate(s, nan)", lambda: norm.dilate(1.0, np.full(6, np.nan)), "NaN")
    edge("norm(0)", lambda: norm(np.zeros(6)), lambda r: r == 0.0)
    edge("norm.log_norm(0)", lambda: norm.log_norm(np.zeros(6)), lambda s: s == -np.inf)
    edge("norm(1e-200)", lambda: norm(np.full(6, 1e-200)), lambda r: 0 < r < 1e-100)
    edge("norm(1e200)", lambda: norm(np.full(6, 1e200)), lambda r: np.isfinite(r) and r > 1e150)
    edge("norm.dilate(690, tiny)", lambda: norm.dilate(690.0, np.full(6, 1e-300)),
         lambda y: np.all(np.isfinite(y)) and abs(norm.log_norm(y) - (690 + norm.log_norm(np.full(6, 1e-300)))) < 1e-9)
    edge("norm.dilate(-690, huge)", lambda: norm.dilate(-690.0, np.full(6, 1e300)), lambda y: np.all(np.isfinite(y)) and np.all(y > 0))
    edge("norm.gradient(batch)", lambda: norm.gradient(np.ones((3, 6))), lambda g: g.shape == (3, 6))
    edge("SwitchedNorm(x)", lambda: homatt.design_fixed_time(None, C.MU, 12, 6, 0.05).lyapunov_function(np.ones(6)))
    bad("SwitchedNorm(nan)", lambda: homatt.design_fixed_time(None, C.MU, 12, 6, 0.05).lyapunov_function(np.full(6, np.nan)), "NaN")

    # ---- design
    for label, mu, kw in [("1", 1.0, "mu"), ("-1.5", -1.5, "mu"), ("nan", np.nan, "mu"), ("inf", np.inf, "mu"), ("text", "abc", "mu"),
                          ("None", None, "mu"), ("bool", True, "mu"), ("2/0", "2/0", "mu"), ("list", [1], "mu")]:
        bad(f"design_attitude(mu={label})", lambda mu=mu: homatt.design_attitude(mu, 12, 6), kw)
    for label, K1, kw in [("negative", -12, "K1"), ("zero", 0, "K1"), ("nan", np.nan, "K1"), ("shape", np.eye(2), "K1"),
                          ("indefinite", np.diag([1, -1, 1.0]), "K1"), ("nonsymmetric", np.array([[1, 2, 0], [0, 1, 0], [0, 0, 1.0]]), "K1"),
                          ("text", "x", "K1")]:
        bad(f"design_attitude(K1={label})", lambda K1=K1: homatt.design_attitude(-1 / 3, K1, 6), kw)
    for label, k2, kw in [("negative", -6, "k2"), ("zero", 0, "k2"), ("nan", np.nan, "k2"), ("inf", np.inf, "k2"), ("text", "six", "k2"), ("None", None, "k2")]:
        bad(f"design_attitude(k2={label})", lambda k2=k2: homatt.design_attitude(-1 / 3, 12, k2), kw)
    for label, eps, kw in [("0", 0.0, "epsilon"), ("negative", -0.1, "epsilon"), ("too big", 0.5, "epsilon"), ("nan", np.nan, "epsilon"),
                           ("inf", np.inf, "epsilon"), ("text", "e", "epsilon")]:
        bad(f"design_attitude(epsilon={label})", lambda eps=eps: homatt.design_attitude(-1 / 3, 12, 6, eps), kw)
    for label, kwargs, kw in [("mu1=0", dict(mu1=0.0), "mu1"), ("mu1=1", dict(mu1=1.0), "mu1"), ("mu1=nan", dict(mu1=np.nan), "mu1"),
                              ("mu2=0", dict(mu2=0.0), "mu2"), ("mu2=-2", dict(mu2=-2.0), "mu2"), ("mu2=0.5", dict(mu2=0.5), "mu2"),
                              ("epsilon=1", dict(epsilon=1.0), "epsilon"), ("k2=0", dict(k2=0.0), "k2")]:
        bad(f"design_fixed_time({label})", lambda kwargs=kwargs: homatt.design_fixed_time(**kwargs), kw)
    bad("time_to_level(-1)", lambda: d.time_to_level(np.ones(6), -1.0), "level")
    bad("time_to_level(nan)", lambda: d.time_to_level(np.ones(6), np.nan), "level")
    bad("time_to_level(xi nan)", lambda: d.time_to_level(np.full(6, np.nan), 0.0), "NaN")
    bad("uniform_time_to_level(mu<0)", lambda: d.uniform_time_to_level(0.1), "mu > 0")
    bad("time_to_level(0) for mu=0", lambda: homatt.design_attitude(0.0, 12, 6).time_to_level(np.ones(6), 0.0), "level")
    edge("design_attitude('-1/3')", lambda: homatt.design_attitude("-1/3", 12, 6, 0.05), lambda x: abs(x.rho - 0.421568) < 1e-6)
    edge("design_attitude(mu=-1)", lambda: homatt.design_attitude(-1.0, 12, 6), lambda x: x.rho > 0)
    edge("design_attitude(numpy scalars)", lambda: homatt.design_attitude(np.float32(-1 / 3), np.int64(12), np.float64(6)), lambda x: x.rho > 0)
    edge("settling_time_bound(0)", lambda: d.settling_time_bound(np.zeros(6)), lambda t: t == 0.0)

    # ---- controllers
    bad("HomogeneousController(str)", lambda: homatt.HomogeneousController("design"), "AttitudeDesign")
    bad("HomogeneousController(fixed)", lambda: homatt.HomogeneousController(homatt.design_fixed_time()), "AttitudeDesign")
    bad("FixedTimeController(attitude)", lambda: homatt.FixedTimeController(d), "FixedTimeDesign")
    for label, kwargs, kw in [("alpha=1.5", dict(alpha=1.5), "alpha"), ("alpha=0", dict(alpha=0.0), "alpha"), ("alpha=nan", dict(alpha=np.nan), "alpha"),
                              ("kp=-1", dict(kp=-1.0), "kp"), ("kd=nan", dict(kd=np.nan), "kd"), ("jacobian", dict(jacobian="left"), "jacobian"),
                              ("kp shape", dict(kp=np.eye(2)), "kp")]:
        bad(f"ShiFiniteTime({label})", lambda kwargs=kwargs: homatt.ShiFiniteTime(**kwargs), kw)
    for label, kwargs, kw in [("kp=0", dict(kp=0.0), "kp"), ("kd=-6", dict(kd=-6.0), "kd"), ("kp text", dict(kp="twelve"), "kp"),
                              ("kd inf", dict(kd=np.inf), "kd")]:
        bad(f"LinearPD({label})", lambda kwargs=kwargs: homatt.LinearPD(**kwargs), kw)
    edge("LinearPD(kp '12')", lambda: homatt.LinearPD(kp="12", kd="6")(np.ones(6)), lambda u: np.allclose(u, -18 * np.ones(3)))
    bad("PythonController(3)", lambda: homatt.PythonController(3), "callable")
    ctrls = {"u_hom": homatt.HomogeneousController(d), "u_2": homatt.LinearPD(), "u_1": homatt.ShiFiniteTime(),
             "u_fxt": homatt.FixedTimeController(homatt.design_fixed_time())}
    for cname, ctrl in ctrls.items():
        for label, value, kw in [("nan", np.full(6, np.nan), "NaN"), ("shape", np.zeros(3), "shape"), ("string", "xi", "array"),
                                 ("inf", np.full(6, np.inf), "NaN")]:
            bad(f"{cname}(xi {label})", lambda ctrl=ctrl, value=value: ctrl(value), kw)
        edge(f"{cname}(0)", lambda ctrl=ctrl: ctrl(np.zeros(6)), lambda u: np.array_equal(u, np.zeros(3)))
        edge(f"{cname}(1e6)", lambda ctrl=ctrl: ctrl(np.full(6, 1e6) * [1e-6 * np.pi / 2, 1e-6, 1e-6, 1, 1, 1]))
    bad("PythonController returns 2", lambda: homatt.PythonController(lambda xi: np.zeros(2))(np.ones(6)), "3 numbers")

    # ---- references
    bad("ConstantAttitude(2I)", lambda: homatt.ConstantAttitude(2 * np.eye(3)), "rotation")
    bad("ConstantAttitude(batch)", lambda: homatt.ConstantAttitude(np.stack([np.eye(3)] * 2)), "one rotation")
    bad("ConstantAttitude.evaluate(nan)", lambda: homatt.ConstantAttitude().evaluate(np.nan), "NaN")
    bad("IntegratedReference(omega nan)", lambda: homatt.IntegratedReference(lambda t: np.full(np.shape(t) + (3,), np.nan),
                                                                              lambda t: np.zeros(np.shape(t) + (3,)), horizon=1.0), "NaN")
    bad("IntegratedReference(omega shape)", lambda: homatt.IntegratedReference(lambda t: np.zeros(2), lambda t: np.zeros(3), horizon=1.0), "shape")
    bad("IntegratedReference(horizon -1)", lambda: homatt.IntegratedReference(C.omega_d, horizon=-1), "horizon")
    bad("IntegratedReference(horizon nan)", lambda: homatt.IntegratedReference(C.omega_d, horizon=np.nan), "horizon")
    bad("IntegratedReference(horizon text)", lambda: homatt.IntegratedReference(C.omega_d, horizon="10"), "horizon")
    bad("IntegratedReference(table_step 0)", lambda: homatt.IntegratedReference(C.omega_d, horizon=1.0, table_step=0), "table_step")
    bad("IntegratedReference(no domega)", lambda: homatt.IntegratedReference(lambda t: t, horizon=1.0), "domega_d")
    bad("IntegratedReference(not callable)", lambda: homatt.IntegratedReference(3, 4, horizon=1.0), "callable")
    bad("IntegratedReference(R_d0 bad)", lambda: homatt.IntegratedReference(C.omega_d, R_d0=2 * np.eye(3), horizon=1.0), "rotation")
    ref = homatt.paper_reference(5.0)
    bad("reference.evaluate(t > horizon)", lambda: ref.evaluate(10.0), "horizon")
    bad("reference.evaluate(t < 0)", lambda: ref.evaluate(-1.0), "horizon")
    bad("reference.evaluate(nan)", lambda: ref.evaluate(np.nan), "NaN")
    bad("reference.evaluate(text)", lambda: ref.evaluate("now"), "array")
    for label, coef, kw in [("shape", np.zeros((2, 2)), "shape"), ("nan", [[np.nan, 0, 0]], "NaN"), ("empty", np.zeros((0, 3)), "shape"),
                            ("text", "x", "array")]:
        bad(f"PolynomialRate({label})", lambda coef=coef: homatt.PolynomialRate(coef), kw)
    bad("FunctionReference(non-callable)", lambda: homatt.FunctionReference(1, 2, 3), "callable")
    fr_nan = homatt.FunctionReference(lambda t: np.broadcast_to(np.eye(3), np.shape(t) + (3, 3)),
                                      lambda t: np.full(np.shape(t) + (3,), np.nan), lambda t: np.zeros(np.shape(t) + (3,)))
    bad("FunctionReference returns NaN", lambda: fr_nan.evaluate(np.array([0.0])), "NaN")
    fr_rot = homatt.FunctionReference(lambda t: 2 * np.broadcast_to(np.eye(3), np.shape(t) + (3, 3)),
                                      lambda t: np.zeros(np.shape(t) + (3,)), lambda t: np.zeros(np.shape(t) + (3,)))
    bad("FunctionReference returns 2I", lambda: fr_rot.evaluate(np.array([0.0])), "rotation")
    fr_shape = homatt.FunctionReference(lambda t: np.eye(2), lambda t: np.zeros(3), lambda t: np.zeros(3))
    bad("FunctionReference returns (2,2)", lambda: fr_shape.evaluate(0.0), "shape")
    edge("PolynomialRate(constant)", lambda: homatt.PolynomialRate([1.0, 2.0, 3.0])(np.array([0.5, 1.0])), lambda w: np.allclose(w, [[1, 2, 3]] * 2))
    edge("paper_reference.evaluate(horizon)", lambda: ref.evaluate(5.0))

    # ---- plant
    for label, J, kw in [("negative", -np.eye(3), "positive definite"), ("nan", np.full((3, 3), np.nan), "NaN"),
                         ("shape", np.eye(2), "shape"), ("nonsymmetric", np.array([[1, 0.5, 0], [0, 1, 0], [0, 0, 1.0]]), "symmetric"),
                         ("zero", np.zeros((3, 3)), "positive definite"), ("text", "J", "array")]:
        bad(f"RigidBody({label})", lambda J=J: homatt.RigidBody(J), kw)

    # ---- tracker
    bad("AttitudeTracker(controller str)", lambda: homatt.AttitudeTracker("u", C.INERTIA, ref), "Controller")
    bad("AttitudeTracker(reference int)", lambda: homatt.AttitudeTracker(ctrls["u_2"], C.INERTIA, 3), "reference")
    bad("AttitudeTracker(inertia bad)", lambda: homatt.AttitudeTracker(ctrls["u_2"], -np.eye(3), ref), "inertia")
    bad("AttitudeTracker(inertia batch)", lambda: homatt.AttitudeTracker(ctrls["u_2"], np.stack([C.INERTIA] * 2), ref), "inertia")
    for label, lim, kw in [("negative", -1.0, "torque_limit"), ("zero", 0.0, "torque_limit"), ("nan", np.nan, "torque_limit"),
                           ("shape", [1.0, 2.0], "torque_limit"), ("text", "big", "torque_limit")]:
        bad(f"AttitudeTracker(torque_limit {label})", lambda lim=lim: homatt.AttitudeTracker(ctrls["u_2"], C.INERTIA, ref, lim), kw)
    tr = homatt.AttitudeTracker(ctrls["u_hom"], C.INERTIA, ref)
    for label, R in nonrot:
        bad(f"tracker(R {label})", lambda R=R: tr(0.0, R, np.zeros(3)), "rotation" if label not in ("nan", "inf") else "NaN")
    bad("tracker(omega nan)", lambda: tr(0.0, np.eye(3), nan3), "NaN")
    bad("tracker(omega shape)", lambda: tr(0.0, np.eye(3), np.zeros(4)), "shape")
    bad("tracker(t nan)", lambda: tr(np.nan, np.eye(3), np.zeros(3)), "t")
    bad("tracker(t inf)", lambda: tr(np.inf, np.eye(3), np.zeros(3)), "t")
    bad("tracker(t beyond horizon)", lambda: tr(100.0, np.eye(3), np.zeros(3)), "horizon")
    bad("tracker(t text)", lambda: tr("0", np.eye(3), np.zeros(3)), "t")
    bad("tracker(batch mismatch)", lambda: tr(np.zeros(3), np.stack([np.eye(3)] * 2), np.zeros((2, 3))), "t")
    bad("tracker(R/omega batch mismatch)", lambda: tr(0.0, np.stack([np.eye(3)] * 2), np.zeros((3, 3))), "batch")

    class BadRef:
        def __init__(self, out):
            self.out = out

        def evaluate(self, t):
            return self.out

    for label, out, kw in [("nan", (np.eye(3), nan3, np.zeros(3)), "NaN"), ("2I", (2 * np.eye(3), np.zeros(3), np.zeros(3)), "rotation"),
                           ("shape", (np.eye(2), np.zeros(3), np.zeros(3)), "shape"), ("None", None, "reference")]:
        trb = homatt.AttitudeTracker(ctrls["u_2"], C.INERTIA, BadRef(out))
        bad(f"tracker with reference returning {label}", lambda trb=trb: trb(0.0, np.eye(3), np.zeros(3)), kw)
    edge("tracker(step_with_reference)", lambda: tr.step_with_reference(np.eye(3), np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3)).torque)
    edge("tracker(float32 R)", lambda: tr(0.0, np.eye(3, dtype=np.float32), np.zeros(3)))
    edge("tracker(list R)", lambda: tr(0, np.eye(3).tolist(), [0, 0, 0]))
    edge("tracker(batch)", lambda: tr(np.zeros(2), np.stack([np.eye(3)] * 2), np.zeros((2, 3))), lambda M: M.shape == (2, 3))
    bad("torque_law(inertia bad)", lambda: homatt.torque_law(np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3), np.zeros(3), -np.eye(3)), "inertia")
    bad("torque_law(nan)", lambda: homatt.torque_law(nan3, np.eye(3), np.zeros(3), np.zeros(3), np.zeros(3), C.INERTIA), "NaN")

    # ---- sensor and disturbances
    for label, a, kw in [("negative", -0.1, "amplitude"), ("nan", np.nan, "amplitude"), ("inf", np.inf, "amplitude"), ("text", "0.05", "amplitude"),
                         ("bool", True, "amplitude"), ("None", None, "amplitude"), ("list", [0.05], "amplitude")]:
        bad(f"MeasurementNoise({label})", lambda a=a: homatt.MeasurementNoise(a, 0.05), kw)
    edge("MeasurementNoise(float32)", lambda: homatt.MeasurementNoise(np.float32(0.05), np.float64(0.05)), lambda n: n.attitude == np.float32(0.05))
    bad("MeasurementNoise.draw(seed -1)", lambda: homatt.MeasurementNoise().draw(-1, 3), "seed")
    bad("MeasurementNoise.draw(seed text)", lambda: homatt.MeasurementNoise().draw("a", 3), "seed")
    bad("MeasurementNoise.draw(count -1)", lambda: homatt.MeasurementNoise().draw(1, -1), "count")
    for label, kwargs, kw in [("mode", dict(mode="state"), "mode"), ("gain shape", dict(gain=np.eye(2)), "gain"), ("gain nan", dict(gain=np.full((3, 3), np.nan)), "gain"),
                              ("gain text", dict(gain="g"), "gain")]:
        bad(f"RatePerturbation({label})", lambda kwargs=kwargs: homatt.RatePerturbation(**kwargs), kw)
    for label, t, kw in [("shape", [1.0, 2.0], "torque"), ("nan", [np.nan, 0, 0], "torque"), ("text", "t", "torque")]:
        bad(f"ConstantTorque({label})", lambda t=t: homatt.ConstantTorque(t), kw)
    for label, a, kw in [("negative", -1.0, "amplitude"), ("nan", np.nan, "amplitude"), ("text", "1", "amplitude")]:
        bad(f"RandomTorque({label})", lambda a=a: homatt.RandomTorque(a), kw)
    bad("TorqueDisturbance(3)", lambda: homatt.TorqueDisturbance(3), "callable")

    # ---- simulate
    u2, uh = ctrls["u_2"], ctrls["u_hom"]
    base = dict(controller=u2, inertia=C.INERTIA, reference=ref, R0=C.R0, omega0=C.OMEGA0, t_final=0.05)

    def sim(**kw):
        args = dict(base)
        args.update(kw)
        return homatt.simulate(**args)

    for label, kw, word in [
        ("dt=0", dict(dt=0.0), "dt"), ("dt<0", dict(dt=-1e-3), "dt"), ("dt nan", dict(dt=np.nan), "dt"), ("dt text", dict(dt="1ms"), "dt"),
        ("t_final=0", dict(t_final=0.0), "t_final"), ("t_final nan", dict(t_final=np.nan), "t_final"), ("t_final inf", dict(t_final=np.inf), "t_final"),
        ("t_final not multiple", dict(t_final=0.0505), "multiple"), ("t_final beyond horizon", dict(t_final=6.0), "horizon"),
        ("control_period not multiple", dict(control_period=1.5e-3), "multiple"), ("control_period<dt", dict(control_period=5e-4), "multiple"),
        ("sampling", dict(sampling="continuous"), "sampling"), ("noise type", dict(noise=0.05), "noise"),
        ("perturbation type", dict(perturbation="torque"), "perturbation"), ("disturbance type", dict(disturbance=lambda t, R, w: w), "TorqueDisturbance"),
        ("seed -1", dict(noise=homatt.MeasurementNoise(), seed=-1), "seed"), ("seed text", dict(noise=homatt.MeasurementNoise(), seed="s"), "seed"),
        ("record_every 0", dict(record_every=0), "record_every"), ("record_every 1.5", dict(record_every=1.5), "record_every"),
        ("inertia bad", dict(inertia=-np.eye(3)), "inertia"), ("controller_inertia bad", dict(controller_inertia=np.eye(2)), "controller_inertia"),
        ("R0 bad", dict(R0=2 * np.eye(3)), "rotation"), ("R0 batch", dict(R0=np.stack([np.eye(3)] * 2)), "one initial state"),
        ("omega0 nan", dict(omega0=nan3), "NaN"), ("omega0 shape", dict(omega0=np.zeros(2)), "shape"),
        ("omega0 huge", dict(omega0=np.array([1e6, 0, 0])), "diverged"), ("torque_limit bad", dict(torque_limit=-1.0), "torque_limit"),
        ("norm type", dict(norm="mine"), "monitor"), ("norm array", dict(norm=np.eye(6)), "monitor"), ("controller list", dict(controller=[u2]), "one controller"),
        ("controller str", dict(controller="u_2"), "Controller"), ("reference none", dict(reference=None), "reference"),
        ("integrator", dict(integrator="RK4"), "integrator"), ("progress bad", dict(progress=3), "progress"),
    ]:
        bad(f"simulate({label})", lambda kw=kw: sim(**kw), word)
    # a user torque that returns NaN or the wrong shape is named when it is built (one call at rest)
    bad("simulate(disturbance nan)", lambda: sim(disturbance=homatt.TorqueDisturbance(
        lambda t, R, w: np.array([np.nan, 0, 0]))), "TorqueDisturbance")
    bad("simulate(disturbance shape)", lambda: sim(disturbance=homatt.TorqueDisturbance(
        lambda t, R, w: np.zeros(2))), "TorqueDisturbance")
    edge("simulate(u_hom noisy)", lambda: sim(controller=uh, noise=homatt.MeasurementNoise(), seed=2).xi)
    edge("simulate(stage)", lambda: sim(sampling="stage").xi)
    edge("simulate(record_every 7)", lambda: sim(record_every=7).time, lambda t: t[-1] == 0.05 * (1 + 0) or abs(t[-1] - 0.05) < 1e-12)
    edge("simulate(torque_limit tiny)", lambda: sim(torque_limit=1e-6).torque, lambda M: np.all(np.abs(M) <= 1e-6))
    edge("simulate(control_period 5 ms)", lambda: sim(control_period=5e-3).xi)
    edge("simulate(omega0 300 rad/s)", lambda: sim(omega0=np.array([300.0, 0, 0])).xi)
    R0b = np.stack([np.eye(3)] * 3)
    w0b = np.zeros((3, 3))
    for label, kw, word in [("lengths", dict(R0=R0b, omega0=np.zeros((2, 3))), "same N"), ("seeds length", dict(seeds=[1, 2]), "seeds"),
                            ("controllers length", dict(controller=[u2, u2]), "controller"), ("sensor length", dict(sensor=[None]), "sensor"),
                            ("inertia count", dict(inertia=np.stack([C.INERTIA] * 2)), "inertia"), ("store", dict(store="all"), "store"),
                            ("stop_tolerance", dict(stop_tolerance=-1.0), "stop_tolerance"), ("saveat", dict(saveat=3), "saveat"),
                            ("on_divergence", dict(on_divergence="ignore"), "on_divergence"), ("threads 0", dict(threads=0), "threads"),
                            ("empty batch", dict(R0=np.zeros((0, 3, 3)), omega0=np.zeros((0, 3))), "trajector")]:
        args = dict(controller=u2, inertia=C.INERTIA, reference=ref, R0=R0b, omega0=w0b, t_final=0.05)
        args.update(kw)
        bad(f"simulate_batch({label})", lambda args=args: homatt.simulate_batch(**args), word)
    edge("simulate_batch(summary)", lambda: homatt.simulate_batch(u2, C.INERTIA, ref, R0b, w0b, 0.05, saveat=homatt.SaveAt.summary()).summary.final_xi)
    for label, kw, word in [("every -1", dict(every=-1), "every"), ("jumps 1.5", dict(jumps=1.5), "jumps"), ("window nan", dict(window_start=np.nan), "window_start"),
                            ("window -1", dict(window_start=-1.0), "window_start")]:
        bad(f"SaveAt({label})", lambda kw=kw: homatt.SaveAt(**kw), word)
    bad("solve(plant type)", lambda: homatt.solve(C.INERTIA, homatt.AttitudeTracker(u2, C.INERTIA, ref), R0b, w0b, 0.05), "plant")
    bad("ExplicitRKMK(inconsistent)", lambda: homatt.ExplicitRKMK("bad", [[0]], [0.5], [0], 1), "tableau")
    bad("set_num_threads(0)", lambda: homatt.set_num_threads(0), "threads")
    bad("set_num_threads('2')", lambda: homatt.set_num_threads("2"), "threads")

    # ---- results files
    tmp = Path(tempfile.mkdtemp(prefix="homatt-probe-"))
    good = sim()
    good.save(tmp / "good.npz")
    raw = (tmp / "good.npz").read_bytes()
    (tmp / "empty.npz").write_bytes(b"")
    (tmp / "truncated.npz").write_bytes(raw[: len(raw) // 2])
    (tmp / "garbage.npz").write_bytes(os.urandom(2000))
    (tmp / "text.npz").write_text("{\"not\": \"npz\"}")
    import numpy as _np

    _np.savez(tmp / "other.npz", a=_np.zeros(3))
    for label in ("empty", "truncated", "garbage", "text", "other", "missing"):
        bad(f"SimulationResult.load({label})", lambda label=label: homatt.SimulationResult.load(tmp / f"{label}.npz"), label if label != "text" else "corrupt")
    bad("SimulationResult.load(folder)", lambda: homatt.SimulationResult.load(tmp), "not a file")
    edge("SimulationResult.load(good)", lambda: homatt.SimulationResult.load(tmp / "good.npz").xi, lambda xi: np.array_equal(xi, good.xi))
    (tmp / "a_file").write_text("x")
    bad("SimulationResult.save(under a file)", lambda: good.save(tmp / "a_file" / "r.npz"), "file")
    bad("control_energy(beyond)", lambda: good.control_energy(1.0), "t_final")
    bad("control_energy(nan)", lambda: good.control_energy(np.nan), "t_final")
    bad("settling_time(0)", lambda: good.settling_time(0.0), "threshold")
    bad("settling_time(nan)", lambda: good.settling_time(np.nan), "threshold")
    bad("first_time_below(-1)", lambda: good.first_time_below(-1.0), "threshold")

    # ---- the command line (one line on stderr, exit 2)
    from homatt.cli import main

    def cli(*argv):
        import contextlib
        import io

        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            try:
                code = main(list(argv))
            except SystemExit as exc:
                code = exc.code
        text = err.getvalue().strip()
        if code != 2:
            return ("exit", code, text)
        lines = [ln for ln in text.splitlines() if ln.strip()]
        if any("Traceback" in ln for ln in lines):
            raise RuntimeError("traceback: " + text)
        raise ValueError(lines[-1] if lines else "")

    for label, argv, word in [("design mu 2", ("design", "--mu", "2"), "mu"), ("design k1 abc", ("design", "--k1", "abc"), "k1"),
                              ("design k1 2 numbers", ("design", "--k1", "1,2"), "k1"), ("design epsilon 1", ("design", "--epsilon", "1"), "epsilon"),
                              ("design xi0 5", ("design", "--xi0", "1,2,3,4,5"), "xi0"), ("design fixed mu1 2", ("design", "--fixed-time", "--mu1", "2"), "mu1"),
                              ("design level -1", ("design", "--mu", "0", "--level", "-1"), "level"), ("design k2 nan", ("design", "--k2", "nan"), "k2"),
                              ("reproduce seeds 0", ("reproduce", "--seeds", "0", "--quiet"), "seeds"), ("reproduce t-final 5", ("reproduce", "--t-final", "5", "--quiet"), "t_final"),
                              ("reproduce t-final nan", ("reproduce", "--t-final", "nan", "--quiet"), "t_final"),
                              ("reproduce out is a file", ("reproduce", "--out", str(tmp / "a_file"), "--quiet"), "file"),
                              ("reproduce out under a file", ("reproduce", "--out", str(tmp / "a_file" / "x"), "--quiet"), "file"),
                              ("reproduce out unwritable", ("reproduce", "--out", "/proc/homatt", "--quiet"), "writable"),
                              ("verify samples 0", ("verify", "--samples", "0", "--quiet"), "samples"),
                              ("verify chunk 0", ("verify", "--chunk-size", "0", "--quiet"), "chunk"),
                              ("verify omega-max -1", ("verify", "--omega-max", "-1", "--quiet"), "omega"),
                              ("verify out is a file", ("verify", "--samples", "10", "--out", str(tmp / "a_file"), "--quiet"), "file"),
                              ("unknown command", ("fly",), "invalid choice"), ("bad option", ("design", "--wings"), "unrecognized")]:
        bad(f"cli {label}", lambda argv=argv: cli(*argv), word)
    edge("cli design", lambda: cli("design"), lambda r: r[1] == 0)
    edge("cli design json", lambda: cli("design", "--json"), lambda r: r[1] == 0)
    edge("cli design fixed", lambda: cli("design", "--fixed-time"), lambda r: r[1] == 0)

    # ---- verify (needs the dask extra)
    try:
        import distributed  # noqa: F401
        import pyarrow  # noqa: F401

        from homatt.studies.verify import run_verification
    except ImportError as exc:
        _optional_group("verify", exc)
        run_verification = None
    if run_verification is not None:
        vout = tmp / "v"
        for label, kw, word in [("samples 0", dict(samples=0), "samples"), ("chunk 0", dict(chunk_size=0), "chunk_size"),
                                ("shell 2", dict(shell_fraction=2), "shell_fraction"), ("shell nan", dict(shell_fraction=np.nan), "shell_fraction"),
                                ("omega -1", dict(omega_max=-1.0), "omega_max"), ("t_final 0", dict(t_final=0.0), "t_final"),
                                ("seed -1", dict(seed=-1), "seed"), ("controller", dict(controller="u_9"), "controller"),
                                ("workers 0", dict(workers=0), "workers"), ("tolerance 0", dict(tolerance=0.0), "tolerance"),
                                ("out is a file", dict(out=tmp / "a_file"), "file"), ("scheduler empty", dict(scheduler=" "), "scheduler")]:
            args = dict(samples=10, out=vout, progress=False)
            args.update(kw)
            bad(f"run_verification({label})", lambda args=args: run_verification(**args), word)
        bad("run_verification(unreachable scheduler)", lambda: run_verification(samples=10, out=vout, progress=False, scheduler="tcp://127.0.0.1:9",
                                                                                  scheduler_timeout=2.0), "scheduler")

    # ---- the implicit digital laws, scenarios, the studies' settings, python-control
    from homatt.controllers import ImplicitFixedTimeController, ImplicitHomogeneousController

    fxd = homatt.design_fixed_time(None, C.MU, C.K1, C.K2, C.EPSILON)
    bad("ImplicitHomogeneousController(h 0)", lambda: ImplicitHomogeneousController(d, 0.0), "control_period")
    bad("ImplicitHomogeneousController(h nan)", lambda: ImplicitHomogeneousController(d, np.nan), "control_period")
    bad("ImplicitHomogeneousController(h text)", lambda: ImplicitHomogeneousController(d, "1ms"), "control_period")
    bad("ImplicitHomogeneousController(design)", lambda: ImplicitHomogeneousController(fxd, 1e-3), "AttitudeDesign")
    bad("ImplicitFixedTimeController(design)", lambda: ImplicitFixedTimeController(d, 1e-3), "FixedTimeDesign")
    imp = ImplicitHomogeneousController(d, 1e-3)
    bad("implicit(xi nan)", lambda: imp(np.full(6, np.nan)), "NaN")
    bad("implicit(xi shape 5)", lambda: imp(np.zeros(5)), "shape")
    edge("implicit(xi 1e-200)", lambda: imp(np.full(6, 1e-200)), lambda u: np.all(np.isfinite(u)))
    edge("implicit(xi 1e3)", lambda: imp(np.full(6, 1e3)), lambda u: np.all(np.isfinite(u)))
    edge("implicit(0)", lambda: imp(np.zeros(6)), lambda u: np.all(u == 0))
    bad("simulate(implicit, other period)", lambda: homatt.simulate(imp, C.INERTIA, homatt.ConstantAttitude(), np.eye(3),
                                                                    np.zeros(3), 0.01, control_period=2e-3), "control_period")
    from homatt.scenario import load_scenario

    for label, text, word in [("no t_final", "dt = 0.001", "t_final"), ("unknown key", "t_final = 1\nspeed = 2", "speed"),
                              ("bad inertia", "t_final = 1\n[plant]\ninertia = [1, 2]", "plant.inertia"),
                              ("nan omega", "t_final = 1\n[initial]\nomega = [nan, 0, 0]", "initial.omega"),
                              ("controller key", "t_final = 1\n[controller]\ntype = \"u_2\"\nalpha = 1", "controller.alpha"),
                              ("bad mu", "t_final = 1\n[controller]\nmu = 3", "controller"),
                              ("bad toml", "t_final = = 1", "TOML")]:
        bad(f"load_scenario({label})", lambda text=text: load_scenario(text), word)
    from homatt.studies.robustness import predicted_slopes, robustness_settings

    bad("robustness_settings(points 1)", lambda: robustness_settings(points=1), "points")
    bad("robustness_settings(seeds 0)", lambda: robustness_settings(seeds=0), "seeds")
    bad("robustness_settings(degrees 1)", lambda: robustness_settings(degrees=["1"]), "degrees")
    bad("robustness_settings(window)", lambda: robustness_settings(t_final=3.0, window_start=4.0), "window_start")
    bad("predicted_slopes(kind)", lambda: predicted_slopes(-0.3, "storm"), "kind")
    from homatt.studies.sampling_study import sampling_settings

    bad("sampling_settings(seeds -1)", lambda: sampling_settings(seeds=-1), "seeds")
    for label, argv, word in [("simulate missing file", ("simulate", str(tmp / "none.toml"), "--quiet"), "scenario"),
                              ("simulate no file", ("simulate",), "scenario"),
                              ("robustness points 2", ("robustness", "--points", "2", "--quiet"), "points"),
                              ("sampling seeds 0", ("sampling", "--seeds", "0", "--quiet"), "seeds"),
                              ("sampling workers 0", ("sampling", "--workers", "0", "--quiet"), "workers")]:
        bad(f"cli {label}", lambda argv=argv: cli(*argv), word)
    try:
        import control  # noqa: F401

        from homatt.integrations.control import initial_state, linearized_error_system, tracking_system
    except ImportError as exc:
        _optional_group("python-control", exc)
        tracking_system = None
    if tracking_system is not None:
        bad("tracking_system(controller)", lambda: tracking_system(u2), "AttitudeTracker")
        bad("initial_state(R bad)", lambda: initial_state(np.ones((3, 3)), np.zeros(3)), "rotation")
        bad("initial_state(omega nan)", lambda: initial_state(np.eye(3), [np.nan, 0, 0]), "NaN")
        bad("linearized_error_system(mu<0)", lambda: linearized_error_system(homatt.HomogeneousController(d), C.INERTIA),
            "differentiable")
        bad("linearized_error_system(J)", lambda: linearized_error_system(u2, -np.eye(3)), "positive definite")
        edge("linearized_error_system(u_2)", lambda: linearized_error_system(u2, C.INERTIA).poles())

    # ---- extremes of the design, the simulator and the vehicle design (issue 16 item 7)
    import dataclasses

    d3 = homatt.design_attitude(-1 / 3, 12, 6, 0.05)
    hom = homatt.HomogeneousController(d3)
    cref = homatt.ConstantAttitude()
    bad("simulate(norm of dimension 3)", lambda: homatt.simulate(hom, C.INERTIA, cref, np.eye(3), np.zeros(3), 0.01,
                                                                 monitor=homatt.HomogeneousNorm(np.eye(3), np.eye(3))),
        "6-dimensional")
    bad("simulate(t_final 1e12)", lambda: homatt.simulate(hom, C.INERTIA, cref, np.eye(3), np.zeros(3), 1e12), "t_final")
    bad("simulate(dt 1e-300)", lambda: homatt.simulate(hom, C.INERTIA, cref, np.eye(3), np.zeros(3), 1.0, dt=1e-300),
        "dt")
    bad("simulate(record_every 1e30)", lambda: homatt.simulate(hom, C.INERTIA, cref, np.eye(3), np.zeros(3), 0.01,
                                                               saveat=homatt.SaveAt(every=10**30)), "every")
    bad("design_attitude(K1 10**400)", lambda: homatt.design_attitude(-1 / 3, 10**400, 6), "K1")
    bad("design_attitude(K1 1e308)", lambda: homatt.design_attitude(-1 / 3, 1e308, 6), "K1")
    bad("design_attitude(K1 1e-308)", lambda: homatt.design_attitude(-1 / 3, 1e-308, 6), "K1")
    bad("design_attitude(k2 1e308)", lambda: homatt.design_attitude(-1 / 3, 12, 1e308), "k2")
    bad("design_attitude(K1 matrix 1e200)", lambda: homatt.design_attitude(-1 / 3, 1e200 * np.eye(3), 6), "K1")
    bad("replace(design, epsilon)", lambda: homatt.HomogeneousController(dataclasses.replace(d3, epsilon=0.2)),
        "inconsistent")
    bad("replace(design, mu)", lambda: dataclasses.replace(d3, mu=0.5), "inconsistent")
    bad("replace(design, rho)", lambda: dataclasses.replace(d3, rho=10.0), "inconsistent")
    fx3 = homatt.design_fixed_time(None, -1 / 3, 12, 6, 0.05)
    bad("replace(fixed-time, bound)", lambda: dataclasses.replace(fx3, fixed_time_bound=0.1), "inconsistent")
    from homatt.studies.verify import replay_sample

    bad("replay_sample(no folder)", lambda: replay_sample(tmp / "nowhere", 0), "settings")
    bad("replay_sample(-1)", lambda: replay_sample(tmp / "nowhere", -1), "settings")
    for label, kw, word in [("inertia 1e300", dict(inertia=[1e300] * 3), "inertia"),
                            ("inertia 2", dict(inertia=[1.0, 2.0]), "inertia"),
                            ("limit 0", dict(torque_limit=0.0), "torque_limit"),
                            ("limit 1e300", dict(torque_limit=1e300), "torque_limit"),
                            ("limit nan", dict(torque_limit=np.nan), "torque_limit"),
                            ("angle 200 deg", dict(max_angle=3.5), "max_angle"),
                            ("rate 1e300", dict(max_rate=1e300), "max_rate"),
                            ("rate -1", dict(max_rate=-1.0), "max_rate"),
                            ("one point", dict(max_angle=0.0, max_rate=0.0), "single point"),
                            ("settling 1e-300", dict(settling_time=1e-300), "settling_time"),
                            ("settling nan", dict(settling_time=np.nan), "settling_time"),
                            ("mu 0.5", dict(mu=0.5), "mu"),
                            ("period 0", dict(control_period=0.0), "control_period"),
                            ("margin 1", dict(torque_margin=1.0), "torque_margin"),
                            ("reference no horizon", dict(reference=cref), "reference_horizon"),
                            ("reference int", dict(reference=3, reference_horizon=1.0), "reference")]:
        args = dict(inertia=[0.02, 0.025, 0.03], torque_limit=0.01, max_angle=1.0, max_rate=0.05, certify=False)
        args.update(kw)
        bad(f"design_for_vehicle({label})", lambda args=args: homatt.design_for_vehicle(**args), word)
    bad("design_from_pd(kd 0)", lambda: homatt.design_from_pd(1.0, 0.0, [1, 1, 1], 1.0, 1.0, certify=False), "kd")
    bad("design_from_pd(too strong)", lambda: homatt.design_from_pd(100.0, 20.0, [1, 1, 1], 0.01, 1.0, certify=False),
        "torque_limit")
    edge("design_for_vehicle(pointing)", lambda: homatt.design_for_vehicle([1, 1, 1], 1.0, 1.0, mu=-0.5, certify=False)
         .guarantee.settling_time_bound)
    bad("VehicleDesign.load(missing)", lambda: homatt.VehicleDesign.load(tmp / "none.json"), "design")
    for label, argv, word in [("design specs missing", ("design", "--inertia", "1,1,1"), "--torque-limit"),
                              ("design inertia 2", ("design", "--inertia", "1,1", "--torque-limit", "1", "--max-angle", "9"),
                               "--inertia"),
                              ("design angle 270", ("design", "--inertia", "1,1,1", "--torque-limit", "1", "--max-angle",
                                                    "270"), "--max-angle"),
                              ("design limit abc", ("design", "--inertia", "1,1,1", "--torque-limit", "abc", "--max-angle",
                                                    "9"), "--torque-limit"),
                              ("design from-pd 3", ("design", "--inertia", "1,1,1", "--torque-limit", "1", "--max-angle",
                                                    "9", "--from-pd", "1,2,3"), "--from-pd"),
                              ("design reference x", ("design", "--inertia", "1,1,1", "--torque-limit", "1", "--max-angle",
                                                      "9", "--reference", "x"), "--reference"),
                              ("certify missing", ("certify", str(tmp / "none.json")), "design"),
                              ("verify design missing", ("verify", "--design", str(tmp / "none.json"), "--quiet"), "design")]:
        bad(f"cli {label}", lambda argv=argv: cli(*argv), word)

    # ---- MuJoCo (needs the mujoco extra)
    try:
        from homatt.integrations.mujoco import MujocoRigidBody, rigid_body_mjcf
    except ImportError as exc:
        _optional_group("mujoco", exc)
        MujocoRigidBody = None
    if MujocoRigidBody is not None:
        try:
            body = MujocoRigidBody(C.INERTIA)
        except ImportError as exc:
            _optional_group("mujoco", exc)
            body = None
        if body is not None:
            bad("rigid_body_mjcf(J bad)", lambda: rigid_body_mjcf(-np.eye(3)), "positive definite")
            bad("rigid_body_mjcf(timestep)", lambda: rigid_body_mjcf(C.INERTIA, timestep=0.01), "timestep")
            bad("rigid_body_mjcf(integrator)", lambda: rigid_body_mjcf(C.INERTIA, integrator="leapfrog"), "integrator")
            trm = homatt.AttitudeTracker(u2, C.INERTIA, ref)
            bad("MuJoCo run(huge omega)", lambda: body.run(trm, np.eye(3), np.array([1e6, 0, 0]), 0.1), "diverged")
            bad("MuJoCo run(period)", lambda: body.run(trm, np.eye(3), np.zeros(3), 0.1, control_period=1.5e-3), "control_period")
            bad("MuJoCo run(t_final 0)", lambda: body.run(trm, np.eye(3), np.zeros(3), 0.0), "t_final")
            bad("MuJoCo run(t_final 1e12)", lambda: body.run(trm, np.eye(3), np.zeros(3), 1e12), "t_final")
            bad("MuJoCo run(t_final nan)", lambda: body.run(trm, np.eye(3), np.zeros(3), np.nan), "t_final")
            bad("MuJoCo set_state(R bad)", lambda: body.set_state(2 * np.eye(3), np.zeros(3)), "rotation")
            edge("MuJoCo run", lambda: body.run(trm, np.eye(3), np.zeros(3), 0.05).xi)


# ========================================================================== the worker
def _finite(value) -> bool:
    import numpy as np

    if isinstance(value, (bool, int, str)) or value is None:
        return True
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, tuple):
        return all(_finite(v) for v in value)
    arr = np.asarray(value)
    if arr.dtype.kind in "fc":
        return bool(np.isfinite(arr).all())
    return True


def _run_case(index: int) -> dict:
    try:
        from homatt.errors import HomattError
    except ImportError:  # an older homatt (to measure the probe's counts before the hardening)
        HomattError = ValueError

    name, kind, fn, extra = CASES[index]
    try:
        result = fn()
    except (ValueError, TypeError, HomattError) as exc:
        message = str(exc)
        if kind == "edge":
            return {"outcome": "obscure", "detail": f"an edge call raised {type(exc).__name__}: {message[:200]}"}
        if extra.lower() not in message.lower():
            return {"outcome": "obscure", "detail": f"{type(exc).__name__} without '{extra}': {message[:200]}"}
        return {"outcome": "clear", "detail": f"{type(exc).__name__}: {message[:120]}"}
    except Exception as exc:  # noqa: BLE001 - the probe classifies every exception
        return {"outcome": "obscure", "detail": f"{type(exc).__name__}: {str(exc)[:200]}"}
    if kind == "bad":
        return {"outcome": "silent", "detail": f"returned {str(result)[:120]}"}
    ok = extra(result) if extra is not None else _finite(result)
    return {"outcome": "handled" if ok else "silent", "detail": "" if ok else f"returned {str(result)[:120]}"}


def _worker() -> None:
    import warnings

    warnings.simplefilter("ignore")
    os.environ.setdefault("HOMATT_QUIET_COMPILE", "1")
    # The protocol gets its own descriptor; what the cases print (the CLI's output) goes to stderr.
    proto = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    _build()
    proto.write(json.dumps({"count": len(CASES), "names": [c[0] for c in CASES]}) + "\n")
    for line in sys.stdin:
        index = int(line)
        start = time.perf_counter()
        result = _run_case(index)
        result["seconds"] = round(time.perf_counter() - start, 3)
        result.update(index=index, name=CASES[index][0], kind=CASES[index][1])
        proto.write(json.dumps(result) + "\n")


class _Worker:
    def __init__(self):
        self.proc = subprocess.Popen([sys.executable, __file__, "--worker"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, text=False, bufsize=0)
        self.buffer = b""
        first = self._readline(600)
        if first is None:
            raise RuntimeError("the probe's worker did not start within 600 s")
        hello = json.loads(first)
        self.count, self.names = hello["count"], hello["names"]

    def _readline(self, timeout):
        """One line from the worker, read from the raw descriptor (a buffered reader would hide
        lines from select), or None after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        fd = self.proc.stdout.fileno()
        while b"\n" not in self.buffer:
            ready, _, _ = select.select([fd], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                return None
            chunk = os.read(fd, 65536)
            if not chunk:
                raise RuntimeError("the probe's worker exited")
            self.buffer += chunk
        line, self.buffer = self.buffer.split(b"\n", 1)
        return line.decode()

    def run(self, index: int, timeout: float):
        self.proc.stdin.write(f"{index}\n".encode())
        self.proc.stdin.flush()
        line = self._readline(timeout)
        return None if line is None else json.loads(line)

    def kill(self):
        self.proc.kill()
        self.proc.wait()


def probe(timeout: float = 60.0, verbose: bool = False, workers: int | None = None) -> dict:
    """Run every case; returns ``{"counts": {...}, "cases": [...]}``.

    The cases are cut into contiguous shares, one per worker process (default: one per core),
    run side by side: the shares touch different parts of homatt, so a cold run compiles them in
    parallel.  Each case keeps its own timeout; a worker that hangs or dies is replaced."""
    n = max(1, min(workers or os.cpu_count() or 1, 4))
    pool = [_Worker() for _ in range(n)]
    count, names = pool[0].count, pool[0].names
    bounds = [round(k * count / n) for k in range(n + 1)]
    queues = [list(range(bounds[k], bounds[k + 1])) for k in range(n)]
    results: dict = {}
    pending: dict = {}  # worker slot -> (index, deadline)

    def start(slot):
        if queues[slot]:
            index = queues[slot].pop(0)
            pool[slot].proc.stdin.write(f"{index}\n".encode())
            pool[slot].proc.stdin.flush()
            pending[slot] = (index, time.monotonic() + timeout)

    def replace(slot, outcome, detail):
        index = pending.pop(slot)[0]
        results[index] = {"outcome": outcome, "detail": detail, "index": index, "name": names[index]}
        pool[slot].kill()
        pool[slot] = _Worker()
        start(slot)

    for slot in range(n):
        start(slot)
    while pending:
        for slot in list(pending):
            index, deadline = pending[slot]
            try:
                line = pool[slot]._readline(0.05)
            except RuntimeError as exc:
                replace(slot, "obscure", f"the worker died: {exc}")
                continue
            if line is not None:
                pending.pop(slot)
                results[index] = json.loads(line)
                start(slot)
            elif time.monotonic() > deadline:
                replace(slot, "hang", f"no answer within {timeout:g} s")
    for w in pool:
        w.kill()
    ordered = [results[i] for i in range(count)]
    if verbose:
        for msg in ordered:
            if msg["outcome"] not in ("clear", "handled"):
                print(f"{msg['outcome']:8s} {msg.get('name', msg['index'])}: {msg['detail']}", file=sys.stderr)
    counts: dict = {}
    for r in ordered:
        counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
    return {"counts": counts, "cases": ordered}


def main() -> None:
    if "--worker" in sys.argv:
        _worker()
        return
    timeout = float(sys.argv[sys.argv.index("--timeout") + 1]) if "--timeout" in sys.argv else 60.0
    report = probe(timeout, verbose=True)
    if "--list" in sys.argv:
        for r in report["cases"]:
            print(f"{r['outcome']:8s} {r.get('name', r['index'])}: {r['detail']}")
    total = sum(report["counts"].values())
    print(f"{total} calls: " + ", ".join(f"{k} {v}" for k, v in sorted(report["counts"].items())))


if __name__ == "__main__":
    main()
