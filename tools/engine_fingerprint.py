"""Fingerprint the engine: run 8 closed-loop configurations and save every summary field, record
and jump log, so that two checkouts can be compared bit for bit (and, where they differ, by how much).

    PYTHONPATH=src python tools/engine_fingerprint.py new.npz
    PYTHONPATH=/path/to/other/checkout/src python tools/engine_fingerprint.py old.npz
    python tools/engine_fingerprint.py --compare old.npz new.npz

The configurations: Case 1 (no noise), Case 2 (noise and delta_2 as an acceleration), delta_2 as a
torque, a mixed batch (constant, random and rate perturbations, some rows noisy), a jitted and a
Python user torque, stage sampling with noise and a random torque, a 4 ms control period with a
stop tolerance; six trajectories each, u_hom, the paper's reference.
"""

import sys

import numba
import numpy as np

import homatt
from homatt import (ConstantTorque, MeasurementNoise, RandomTorque, RatePerturbation, SaveAt, TorqueDisturbance,
                    paper_reference)

if len(sys.argv) == 4 and sys.argv[1] == "--compare":
    a, b = np.load(sys.argv[2]), np.load(sys.argv[3])
    differ = [k for k in a.files if k not in b.files or a[k].shape != b[k].shape
              or not np.array_equal(a[k], b[k], equal_nan=True)]
    print(f"{len(differ)} of {len(a.files)} arrays differ" + (": " + ", ".join(differ[:10]) if differ else ""))
    for k in differ:  # how far: the largest difference relative to the array's own scale
        if k in b.files and a[k].shape == b[k].shape and a[k].dtype.kind == "f":
            x, y = a[k], b[k]
            both = np.isfinite(x) & np.isfinite(y)
            scale = max(np.abs(x[both]).max(initial=0.0), np.abs(y[both]).max(initial=0.0), 1e-300)
            mismatch = int(np.sum(np.isfinite(x) != np.isfinite(y)))
            print(f"  {k}: max |a - b| / max |a| = {np.abs(x[both] - y[both]).max(initial=0.0) / scale:.2g}"
                  + (f", {mismatch} finite in one only" if mismatch else ""))
        else:
            print(f"  {k}: not a float array of the same shape")
    sys.exit(1 if differ else 0)
d = homatt.design_attitude(-1 / 3, 12.0, 6.0, 0.05)
u = homatt.HomogeneousController(d)
J = np.diag([1.0, 1.5, 2.0])
ref = paper_reference()
rng = np.random.default_rng(3)
n = 6
R0 = homatt.so3.exp(rng.normal(size=(n, 3)) * 1.2)
w0 = rng.normal(size=(n, 3)) * 0.3


@numba.njit
def fj(t, R, w):
    return np.array([0.01 * np.sin(t), 0.02 * R[0, 1], -0.01 * w[2]])


def fp(t, R, w):
    return np.array([0.01 * np.cos(t), 0.0, 0.003 * R[2, 2]])


NOISE = MeasurementNoise(0.01, 0.02)
CASES = {
    "plain": dict(),
    "case2": dict(sensor=NOISE, disturbances=RatePerturbation()),
    "torque": dict(disturbances=RatePerturbation(mode="torque")),
    "mixed": dict(sensor=[None, MeasurementNoise(0.01, 0.01)] * 3,
                  disturbances=[None, ConstantTorque((0.01, 0, 0)), RandomTorque(0.02),
                                (RatePerturbation(), ConstantTorque((0, 0.01, 0))),
                                (RandomTorque(0.01), RatePerturbation(mode="torque")), None]),
    "jit": dict(disturbances=TorqueDisturbance(fj)),
    "py": dict(disturbances=(RatePerturbation(), TorqueDisturbance(fp))),
    "stage": dict(sampling="stage", sensor=NOISE, disturbances=RandomTorque(0.01)),
    "period": dict(control_period=0.004, sensor=NOISE, stop_tolerance=1e-3),
}
FIELDS = ("converged_time", "final_xi", "energy_sq", "max_norm_increase", "max_abs_torque", "window_mean",
          "jump_count")

out = {}
for name, kw in CASES.items():
    t = 2.0 if name in ("py", "stage") else 4.0
    b = homatt.simulate_batch(u, J, ref, R0, w0, t, saveat=SaveAt(every=50, jumps=4), **kw)
    for field in FIELDS:
        out[f"{name}.{field}"] = np.asarray(getattr(b.summary, field), dtype=float)
    for i, tr in enumerate(b.trajectories):
        out[f"{name}.{i}.R"] = tr.R
        out[f"{name}.{i}.torque"] = tr.torque
        out[f"{name}.{i}.V"] = tr.homogeneous_norm
        out[f"{name}.{i}.jumps"] = np.array(
            [[j.time, *j.xi_before, *j.xi_after, j.norm_before, j.norm_after] for j in tr.jumps]
            if tr.jumps else np.zeros((0, 15)))
np.savez(sys.argv[1], **out)
print("saved", len(out))
