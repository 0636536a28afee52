"""Mutation check: does the test suite catch a wrong formula?

    python tools/mutation_check.py [--only NAME ...] [--list]

Each mutation below is one small, plausible mistake in a core formula (a coefficient of a series,
a transpose, a dropped term, a wrong branch).  For each, the tool copies the repository's tracked
files into a temporary folder, applies the mutation there, runs the named test files against that
copy (``PYTHONPATH`` points at the copy's ``src``; one kernel cache for the whole check, in the
temporary folder: a kernel's cache stamp covers the sources it is compiled from, so a mutation
recompiles exactly the kernels that depend on the mutated module, and nothing stale is loaded)
with ``pytest -x``, and restores the file.  A mutation is *killed* when a test fails, *survives*
when all pass.  It prints a table and exits 1 if any mutation survives.  Not part of CI: each
mutation recompiles the kernels that depend on its module.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# (name, file, old text (must occur exactly once), new text, test files)
MUTATIONS = [
    # ---- SO(3) maps and their series
    ("sinc series t^2/6 -> t^2/5", "src/homatt/so3.py",
     "return 1.0 - t2 * (1.0 / 6.0) * (1.0 - t2 * (1.0 / 20.0)",
     "return 1.0 - t2 * (1.0 / 5.0) * (1.0 - t2 * (1.0 / 20.0)", ["tests/test_so3.py"]),
    ("Exp / J_r: sign of the hat(x) term (0,1) in the shared Rodrigues fill", "src/homatt/so3.py",
     "    out[0, 1] = -a * x2 + b * x0 * x1\n    out[1, 0] = a * x2 + b * x0 * x1",
     "    out[0, 1] = a * x2 + b * x0 * x1\n    out[1, 0] = a * x2 + b * x0 * x1",
     ["tests/test_so3.py"]),
    ("Log: angle 2 atan2 -> atan2", "src/homatt/so3.py",
     "factor = 2.0 * math.atan2(nv, qw) / nv", "factor = math.atan2(nv, qw) / nv", ["tests/test_so3.py"]),
    # (the series' own coefficient, (nv/qw)^2/3 below 1e-8, is invisible in float64: its threshold is)
    ("Log: small-angle series used up to 2e-2 rad", "src/homatt/so3.py",
     "if nv < 1e-8 * qw:", "if nv < 1e-2 * qw:", ["tests/test_so3.py"]),
    ("J_r^-1 series 1/720 -> 1/700", "src/homatt/so3.py",
     "return 1.0 / 12.0 + t2 * (1.0 / 720.0 + t2", "return 1.0 / 12.0 + t2 * (1.0 / 700.0 + t2",
     ["tests/test_so3.py"]),
    ("J_r^-1: half cross term 0.5 -> 0.4", "src/homatt/so3.py",
     "    return (w0 + 0.5 * a0 + c * (s1 * a2 - s2 * a1),", "    return (w0 + 0.4 * a0 + c * (s1 * a2 - s2 * a1),",
     ["tests/test_so3.py"]),
    ("(t - sin t)/t^3 series 1/20 -> 1/21", "src/homatt/so3.py",
     "return (1.0 / 6.0) * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0",
     "return (1.0 / 6.0) * (1.0 - t2 / 21.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0", ["tests/test_so3.py"]),
    ("MRP to matrix: sign of the linear term", "src/homatt/so3.py",
     "    out[0, 1] = a * s0 * s1 - b * s2", "    out[0, 1] = a * s0 * s1 + b * s2", ["tests/test_so3.py", "tests/test_basilisk.py"]),
    # ---- the canonical homogeneous norm
    ("norm: Halley step -2 h h' -> -h h'", "src/homatt/homogeneous.py",
     "step = -2.0 * h * dh / denom if halley else -h / dh", "step = -1.0 * h * dh / denom if halley else -h / dh",
     ["tests/test_homogeneous.py"]),
    ("norm: h'' drops the slope^2 term", "src/homatt/homogeneous.py",
     "return 2.0 * F + math.log(q), slope, d2q * inv_q - slope * slope",
     "return 2.0 * F + math.log(q), slope, d2q * inv_q", ["tests/test_homogeneous.py"]),
    ("norm: warm start's quadratic extrapolation 3 d1 + s3 -> 2 d1 + s3", "src/homatt/homogeneous.py",
     "        return 3.0 * d1 + s3", "        return 2.0 * d1 + s3", ["tests/test_homogeneous.py"]),
    ("norm: loose stop 1e-6 -> 1e-2", "src/homatt/homogeneous.py",
     "if not bisect and abs(step) <= (1e-6 if halley else 1e-9):",
     "if not bisect and abs(step) <= (1e-2 if halley else 1e-9):", ["tests/test_homogeneous.py"]),
    # ---- Theorem 3's design and bounds
    ("eps_tilde with lambda_min(K1)", "src/homatt/design/theorem3.py",
     "lam = float(np.linalg.eigvalsh(K1)[-1])", "lam = float(np.linalg.eigvalsh(K1)[0])", ["tests/test_design.py"]),
    ("eps_mu: sqrt(1 - mu) -> (1 - mu)", "src/homatt/design/theorem3.py",
     "eps_mu = 2.0 * math.sqrt(1.0 - mu) / ((2.0 - mu) * math.sqrt(lam))",
     "eps_mu = 2.0 * (1.0 - mu) / ((2.0 - mu) * math.sqrt(lam))", ["tests/test_design.py"]),
    ("rho: -W drops eps c", "src/homatt/design/theorem3.py",
     "minus_W[3:, 3:] = k2 * (K1inv + K1inv.T) - eps * c * np.eye(3)",
     "minus_W[3:, 3:] = k2 * (K1inv + K1inv.T) - 0.5 * eps * c * np.eye(3)", ["tests/test_design.py"]),
    ("generator: weight 1 - mu -> 1 + mu", "src/homatt/design/theorem3.py",
     "G[:3, :3] *= 1.0 - mu", "G[:3, :3] *= 1.0 + mu", ["tests/test_design.py"]),
    ("settling bound: divide by -mu rho -> rho", "src/homatt/design/theorem3.py",
     "t = (V0 ** (-mu) - lv) / (-mu * rho)", "t = (V0 ** (-mu) - lv) / rho", ["tests/test_design.py"]),
    # ---- a vehicle's set: its level, decay schedule and torque bound (the design search's kernels)
    ("set level: cross term's exponent 2 - mu -> 2 + mu", "src/homatt/design/set_bounds.py",
     "    k1 = 2.0 - mu\n", "    k1 = 2.0 + mu\n", ["tests/test_vehicle_design.py"]),
    ("decay schedule: exponent -1/mu -> 1/mu", "src/homatt/design/set_bounds.py",
     "    return max(0.0, r0 ** (-mu) + mu * rho * t) ** (-1.0 / mu), mu",
     "    return max(0.0, r0 ** (-mu) + mu * rho * t) ** (1.0 / mu), mu", ["tests/test_vehicle_design.py"]),
    ("torque bound: the reference's |g| term without the rate bound w", "src/homatt/design/set_bounds.py",
     "reference = win[k, 2 + i] + win[k, 5 + i] * rate", "reference = win[k, 2 + i] + win[k, 5 + i] * V[k]",
     ["tests/test_vehicle_design.py"]),
    # ---- control laws
    ("u_hom: ||xi||^(1+mu) -> ||xi||^(1-mu)", "src/homatt/controllers/homogeneous.py",
     "scale = math.exp((1.0 + mu) * s) if r > 0.0", "scale = math.exp((1.0 - mu) * s) if r > 0.0",
     ["tests/test_controllers.py", "tests/test_oracles.py"]),
    ("u_fxt: switch at xi^T P xi >= 2", "src/homatt/controllers/homogeneous.py",
     "if p.switched and quadratic_form(p.norm, xi) >= 1.0:", "if p.switched and quadratic_form(p.norm, xi) >= 2.0:",
     ["tests/test_controllers.py", "tests/test_design.py"]),
    ("u_2: K xi drops the last column", "src/homatt/controllers/linear.py",
     "        for j in range(6):\n            acc += p.K[a, j] * xi[j]", "        for j in range(5):\n            acc += p.K[a, j] * xi[j]",
     ["tests/test_controllers.py", "tests/test_oracles.py"]),
    ("u_1: J_r^-T -> J_r^-1", "src/homatt/controllers/shi.py",
     "sgn = -1.0 if p.transpose else 1.0", "sgn = 1.0", ["tests/test_controllers.py"]),
    ("Lee: e_R sin t/t -> 1", "src/homatt/controllers/geometric.py",
     "eR0, eR1, eR2 = s1 * p0, s1 * p1, s1 * p2", "eR0, eR1, eR2 = p0, p1, p2", ["tests/test_geometric.py"]),
    ("implicit law: c = s^2/(2q) -> s^2/q", "src/homatt/controllers/implicit.py",
     "c = s * s / (2.0 * q)", "c = s * s / q", ["tests/test_discretization.py"]),
    # ---- the torque law, saturation, the error map and its jump
    ("torque law drops omega x J omega", "src/homatt/loop/tracker.py",
     "    M[0] = J[0, 0] * a0 + J[0, 1] * a1 + J[0, 2] * a2 + (w[1] * Jw2 - w[2] * Jw1)",
     "    M[0] = J[0, 0] * a0 + J[0, 1] * a1 + J[0, 2] * a2", ["tests/test_oracles.py"]),
    ("torque law: R_d u instead of R_d^T u", "src/homatt/loop/tracker.py",
     "a0 = Rd[0, 0] * u[0] + Rd[1, 0] * u[1] + Rd[2, 0] * u[2]", "a0 = Rd[0, 0] * u[0] + Rd[0, 1] * u[1] + Rd[0, 2] * u[2]",
     ["tests/test_oracles.py"]),
    ("saturation: lower limit +limit", "src/homatt/loop/tracker.py",
     "        elif M[a] < -limit[a]:\n            M[a] = -limit[a]", "        elif M[a] < -limit[a]:\n            M[a] = limit[a]",
     ["tests/test_oracles.py", "tests/test_simulate.py"]),
    ("error map: omega_e = R_d^T (w - wd)", "src/homatt/loop/tracking_error.py",
     "xi[3 + a] = Rd[a, 0] * d0 + Rd[a, 1] * d1 + Rd[a, 2] * d2", "xi[3 + a] = Rd[0, a] * d0 + Rd[1, a] * d1 + Rd[2, a] * d2",
     ["tests/test_oracles.py"]),
    ("error map: R^T R_d instead of R R_d^T", "src/homatt/loop/tracking_error.py",
     "Re[a, b] = R[a, 0] * Rd[b, 0] + R[a, 1] * Rd[b, 1] + R[a, 2] * Rd[b, 2]",
     "Re[a, b] = R[0, a] * Rd[0, b] + R[1, a] * Rd[1, b] + R[2, a] * Rd[2, b]", ["tests/test_oracles.py"]),
    ("jump test at > 1.99 pi", "src/homatt/loop/tracking_error.py",
     "return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) > math.pi", "return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) > 1.99 * math.pi",
     ["tests/test_oracles.py"]),
    # ---- the plant and the integrator
    ("Euler: + omega x J omega", "src/homatt/loop/plant.py",
     "    t0 = M0 - (w1 * Jw2 - w2 * Jw1)", "    t0 = M0 + (w1 * Jw2 - w2 * Jw1)", ["tests/test_oracles.py"]),
    ("RKMK4: stage rate without J_r^-1", "src/homatt/loop/integrators.py",
     "    return jr_inv_times(g0, g1, g2, v0, v1, v2)", "    return v0, v1, v2",
     ["tests/test_plant_reference.py"]),
    ("RKMK4: R Exp -> Exp R", "src/homatt/loop/integrators.py",
     "    exp_into(sig, E)\n    rotate_into(R, E, R_new)", "    exp_into(sig, E)\n    rotate_into(E, R, R_new)",
     ["tests/test_plant_reference.py", "tests/test_oracles.py"]),
    # ---- perturbations, noise, energy
    ("delta_2 acceleration: R_d instead of R_d^T", "src/homatt/loop/disturbances.py",
     "acceleration[0] += Rd[0, 0] * g0 + Rd[1, 0] * g1 + Rd[2, 0] * g2",
     "acceleration[0] += Rd[0, 0] * g0 + Rd[0, 1] * g1 + Rd[0, 2] * g2",
     ["tests/test_oracles.py", "tests/test_simulate.py"]),
    ("random torque dropped", "src/homatt/loop/disturbances.py",
     "            torque[a] += p.held[i, a]", "            torque[a] += 0.0",
     ["tests/test_plant_reference.py"]),
    ("rate noise uses the attitude draw", "src/homatt/loop/sensors.py",
     "w[a] += noise[3 + a]", "w[a] += noise[a]", ["tests/test_simulate.py", "tests/test_engine.py"]),
    ("a disturbance's acceleration dropped", "src/homatt/loop/engine.py",
     "a0 + extra[0], a1 + extra[1], a2 + extra[2]", "a0, a1 + extra[1], a2 + extra[2]",
     ["tests/test_oracles.py", "tests/test_simulate.py"]),
    ("the measured rate does not start from the true rate", "src/homatt/loop/engine.py",
     "        wm[a] = w[a]\n", "        wm[a] = 0.0\n", ["tests/test_parts.py"]),
    ("noise draw in [0, 2) instead of [-1, 1)", "src/homatt/loop/sensors.py",
     "v = -1.0 + 2.0 * next_uniform(state)", "v = 2.0 * next_uniform(state)", ["tests/test_simulate.py", "tests/test_engine.py"]),
    # ---- the adversary behind the practical guarantee
    ("adversary: the square-wave family left out of the steady searches", "src/homatt/studies/real_loop.py",
     'families = [f for f in FAMILIES if f != "feedback" or setting.reference is None]',
     'families = [f for f in FAMILIES if f != "square" and (f != "feedback" or setting.reference is None)]',
     ["tests/test_falsify.py"]),
    ("practical accuracy margin 2 -> 1", "src/homatt/design/real_loop.py",
     "ACCURACY_MARGIN = 2.0", "ACCURACY_MARGIN = 1.0", ["tests/test_falsify.py"]),
    ("adversary: inertia factors ignored (J0 always)", "src/homatt/studies/falsify.py",
     "J = _inertia_member(sp.inertia, lp.inertia_uncertainty, _corner(c[5:8]), c[8:11]) \\\n        if lp.inertia_uncertainty > 0",
     "J = _inertia_member(sp.inertia, 0.0, _corner(c[5:8]), c[8:11]) \\\n        if lp.inertia_uncertainty > 0",
     ["tests/test_falsify.py"]),
    ("slew certificate: the profile's phi'^2 term dropped", "src/homatt/design/certificate.py",
     "top = max(I.hi(abs(q[i] * smin + acc * Je[i])), I.hi(abs(q[i] * smax + acc * Je[i])))",
     "top = max(I.hi(abs(acc * Je[i])), I.hi(abs(acc * Je[i])))", ["tests/test_slew_plan.py"]),
    ("energy drops M_z^2", "src/homatt/loop/engine.py",
     "return h * (M[0] * M[0] + M[1] * M[1] + M[2] * M[2])", "return h * (M[0] * M[0] + M[1] * M[1])",
     ["tests/test_simulate.py", "tests/test_engine.py"]),
]


def tracked_files() -> list[str]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return [line for line in out.splitlines() if line]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", help="run only mutations whose name contains one of these")
    parser.add_argument("--list", action="store_true", help="list the mutations and exit")
    parser.add_argument("--timeout", type=float, default=1200.0, help="seconds per mutation (a hang counts as killed)")
    args = parser.parse_args(argv)
    todo = [m for m in MUTATIONS if not args.only or any(s in m[0] for s in args.only)]
    if args.list:
        for name, path, *_ in todo:
            print(f"{name}  ({path})")
        return 0
    with tempfile.TemporaryDirectory(prefix="homatt-mutants-") as tmp:
        copy = Path(tmp) / "repo"
        for rel in tracked_files():
            dest = copy / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, dest)
        env = dict(os.environ, PYTHONPATH=str(copy / "src"), NUMBA_CACHE_DIR=str(Path(tmp) / "kernels"),
                   PYTHONDONTWRITEBYTECODE="1", HOMATT_NO_WARMUP="1")
        env.pop("HOMATT_NO_CACHE", None)
        where = subprocess.run([sys.executable, "-c", "import homatt; print(homatt.__file__)"], cwd=copy, env=env,
                               capture_output=True, text=True).stdout.strip()
        if not where.startswith(str(copy)):
            print(f"the copy is not what Python imports ({where}); install homatt non-editable or unset it",
                  file=sys.stderr)
            return 2
        rows, survivors, start = [], [], time.perf_counter()
        for name, rel, old, new, tests in todo:
            path = copy / rel
            text = path.read_text()
            if text.count(old) != 1:
                print(f"{name}: its text occurs {text.count(old)} times in {rel} (expected once); fix the table",
                      file=sys.stderr)
                return 2
            path.write_text(text.replace(old, new))
            t0 = time.perf_counter()
            try:
                proc = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests],
                                      cwd=copy, env=env, capture_output=True, text=True, timeout=args.timeout)
                killed = proc.returncode != 0
                failed = [ln.split(" ", 1)[1].split(" - ")[0] for ln in proc.stdout.splitlines()
                          if ln.startswith("FAILED ") or ln.startswith("ERROR ")]
                by = failed[0] if failed else ("exit %d" % proc.returncode if killed else "")
            except subprocess.TimeoutExpired:
                killed, by = True, f"timeout after {args.timeout:.0f} s"
            finally:
                path.write_text(text)
            seconds = time.perf_counter() - t0
            rows.append((name, rel, "killed" if killed else "SURVIVED", by, seconds))
            if not killed:
                survivors.append(name)
            print(f"{'killed  ' if killed else 'SURVIVED'} {seconds:6.0f} s  {name}  [{by}]", flush=True)
        total = time.perf_counter() - start
    print()
    print("| mutation | file | result | first failing test | s |")
    print("|---|---|---|---|---|")
    for name, rel, result, by, seconds in rows:
        print(f"| {name} | {rel.removeprefix('src/homatt/')} | {result} | {by} | {seconds:.0f} |")
    print(f"\n{len(rows)} mutations, {len(rows) - len(survivors)} killed, {len(survivors)} survived, {total / 60:.1f} min")
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main())
