"""Command line: ``homatt design | reproduce | verify``.

Every sub-command exits 0 on success; a user's mistake (a bad argument, an unusable output folder,
an unreadable file, a run already in progress, an unreachable scheduler) prints one line on stderr
and exits 2; a missing optional package exits 3.  Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from dataclasses import replace
import sys
import time
from pathlib import Path

import numpy as np

from . import __version__
from .controllers.integral import HomogeneousIntegralController
from .controllers.rate_setpoint import HomogeneousRateLaw
from .design.certificate import certify_integral_chain
from .design.integral import DEFAULT_PID, design_integral
from .studies.integral_design import design_integral_for_vehicle
from .studies.saved_designs import SavedIntegralDesign, design_from_file_data, load_design
from .design.theorem3 import design_attitude, design_fixed_time, parse_number
from .design.real_loop import LoopSpecs
from .design.vehicle_design import VehicleDesign, design_for_vehicle, design_from_pd
from .errors import HomattError
from .experiments.constants import INERTIA, PRINTED_RHO, PRINTED_SETTLING_TIME, initial_error, paper_reference
from .experiments.paper import reproduce
from .files import atomic_write_text, output_dir, read_json, strict_json
from .integrations.c_export import export_c
from .loop.results import stays_below_from
from .loop.simulate import simulate as homatt_simulate
from .scenario import TEMPLATE, run_scenario, scenario_summary_lines
from .studies.chunked import default_folder
from .studies.slew_plan import PlannedSlew, plan_conditions, plan_reference, plan_slew, plan_slew_for_loop
from .studies.slews import compare_slews, slew_axes, table_lines
from .studies.real_loop import (DEFAULT_ADVERSARY_RUNS, DEFAULT_CHECK_RUNS, design_for_real_loop, falsify_guarantee,
                                practical_guarantee, practical_settings, run_practical_verification)
from .studies.robustness import robustness_settings
from .studies.robustness_report import run_robustness
from .studies.sampling_study import run_sampling_study, sampling_settings
from .studies.verify import default_out, run_verification, summary_lines
from .so3 import exp, log, rotation_angle
from .warmup import GROUPS, compile_kernels

# options that take a value which may look like a negative number ("-1/3")
_VALUE_OPTIONS = {"--mu", "--mu1", "--mu2", "--epsilon", "--k1", "--k2", "--xi0", "--level", "--from-pd", "--from-pid",
                  "--rate-law"}
_SPEC_OPTIONS = ("inertia", "torque_limit", "max_angle", "max_rate", "settling_time", "reference_rate",
                 "reference_acceleration", "from_pd", "control_period", "reference", "save", "torque_margin",
                 "delay", "digital_law", "attitude_noise", "rate_noise", "inertia_uncertainty", "disturbance_torque",
                 "pointing_accuracy", "rate_stability", "check", "adversary")


def _join_negative_values(argv: list[str]) -> list[str]:
    """Turn ``--mu -1/3`` into ``--mu=-1/3`` (argparse would take ``-1/3`` for an option)."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        tok = argv[i]
        if tok in _VALUE_OPTIONS and i + 1 < len(argv) and argv[i + 1].startswith("-"):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def _numbers(text: str, name: str) -> list[float]:
    return [parse_number(part, name) for part in text.replace(";", ",").split(",") if part.strip()]


def _gain_from_text(text: str):
    vals = _numbers(text, "--k1")
    if len(vals) == 1:
        return vals[0]
    if len(vals) == 3:
        return np.diag(vals)
    if len(vals) == 9:
        return np.array(vals).reshape(3, 3)
    raise ValueError("--k1 takes 1 number (k I_3), 3 (a diagonal) or 9 (a 3x3 matrix, row-major)")


def _num(v: float) -> str:
    """A number for people: 6 significant digits, never ``-0``."""
    v = float(v)
    return f"{0.0 if v == 0.0 else v:.6g}"


def _matrix_text(M: np.ndarray) -> str:
    return "\n".join("    [" + " ".join(f"{(0.0 if v == 0 else v):9.5f}" for v in row) + " ]"
                     for row in np.asarray(M))


def _one_number(text, name: str) -> float:
    vals = _numbers(text, name)
    if len(vals) != 1:
        raise ValueError(f"{name} takes one number, got {text!r}")
    return vals[0]


def _inertia_text(text: str) -> np.ndarray:
    """``--inertia``: 3 principal moments or 9 numbers (row-major; brackets allowed, as a 3x3 list
    ``[[a, b, c], [d, e, f], [g, h, i]]``), as the (3, 3) matrix every mode uses."""
    if text.strip().startswith("["):
        try:
            rows = json.loads(text)
        except ValueError:
            rows = None
        flat = rows if isinstance(rows, list) and len(rows) in (3, 9) and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in rows) else None
        if flat is None and isinstance(rows, list) and len(rows) == 3 and all(
                isinstance(r, list) and len(r) == 3 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                            for x in r) for r in rows):
            flat = [x for r in rows for x in r]
        if flat is None:
            raise ValueError(f"--inertia as a list takes [[a, b, c], [d, e, f], [g, h, i]] (numbers, commas between), "
                             f"got {text!r}")
        text = ",".join(repr(float(x)) for x in flat)
    vals = _numbers(text, "--inertia")
    if len(vals) not in (3, 9):
        raise ValueError(f"--inertia takes 3 principal moments or 9 numbers (a 3x3, row-major), got {len(vals)}")
    return np.diag(vals) if len(vals) == 3 else np.array(vals, dtype=float).reshape(3, 3)


def _print_vehicle_design(vd) -> None:
    d = vd.as_dict()
    g = vd.guarantee
    sp = vd.specs
    kind = "u_fxt (Corollary 2)" if vd.fixed_time else "u_hom (Theorem 3)"
    how = "from the PD's gains" if vd.method == "pd" else "from specs"
    print(f"Design {how}: {kind}")
    print(f"  initial set           |theta_e| <= {np.degrees(sp.max_angle):.6g} deg, |omega_e| <= {_num(sp.max_rate)} rad/s")
    if sp.reference_windows is not None:
        print(f"  reference             known over [0, {_num(sp.horizon)}] s ({len(sp.reference_windows)} windows), "
              f"|omega_d| <= "
              f"{_num(sp.reference_rate)} rad/s, |domega_d| <= {_num(sp.reference_acceleration)} rad/s^2")
    else:
        print(f"  reference bounds      |omega_d| <= {_num(sp.reference_rate)} rad/s, |domega_d| <= "
              f"{_num(sp.reference_acceleration)} rad/s^2")
    if vd.fixed_time:
        print(f"  mu1, mu2              {_num(d['mu1'])}, {_num(d['mu'])}")
    else:
        print(f"  mu                    {_num(d['mu'])}")
    print("  K1 =\n" + _matrix_text(np.asarray(d["K1"])))
    print(f"  k2                    {_num(d['k2'])}")
    print(f"  epsilon               {_num(d['epsilon'])}")
    print(f"  rho_tilde             {_num(d['rho'])}" + (f" (mu2), {_num(d['rho1'])} (mu1)" if vd.fixed_time else ""))
    print(f"  settling-time bound   {_num(g.settling_time_bound)} s for every initial error of the set")
    print(f"  torque bound          [{', '.join(_num(v) for v in g.torque_bound)}] N m per axis; limit "
          f"[{', '.join(_num(v) for v in sp.torque_limit)}] (continuous-time bound fits {1 - sp.torque_margin:g} x limit)")
    if vd.certificate is not None:
        state = "certified" if vd.certified else "NOT certified"
        print(f"  {state:21s} {len(vd.certificate.conditions)} conditions in interval arithmetic "
              f"(homatt certify FILE rechecks a saved design)")
    else:
        print("  not certified         (python-flint missing or certify=False)")
    print(f"  applies to            {d['applies_to']}")
    fastest = vd.notes.get("fastest_settling_time_bound")
    if fastest is not None:
        print(f"  fastest the limit allows: {_num(fastest)} s")
    if vd.practical is not None:
        lp = vd.practical.loop
        print(f"The loop as flown: h = {_num(lp.control_period)} s ({lp.digital_law}"
              + (", one period of delay" if lp.delay else "") + f"), noise <= {_num(lp.attitude_noise)} rad / "
              f"{_num(lp.rate_noise)} rad/s per component, inertia +-{_num(100 * lp.inertia_uncertainty)} %, "
              f"disturbance <= {_num(lp.disturbance_torque)} N m, saturation at the limit")
        for line in vd.practical.lines():
            print(line)
    else:
        print(f"  practical guarantee   not computed ({vd.notes.get('practical_skipped', '--check 0')}): "
              "no bound above covers the sampled loop, noise, inertia error or disturbance")


def _loop_specs(args) -> LoopSpecs:
    """The real loop's specs of ``homatt design``'s options."""
    delay = _one_number(args.delay or "0", "--delay")
    if delay not in (0.0, 1.0):
        raise ValueError(f"--delay takes 0 or 1 (control periods of computation delay), got {args.delay!r}")
    return LoopSpecs(
        control_period=_one_number(args.control_period or "0.001", "--control-period"), delay=int(delay),
        digital_law=args.digital_law or "zoh", attitude_noise=_one_number(args.attitude_noise or "0", "--attitude-noise"),
        rate_noise=_one_number(args.rate_noise or "0", "--rate-noise"),
        inertia_uncertainty=_one_number(args.inertia_uncertainty or "0", "--inertia-uncertainty"),
        disturbance_torque=_one_number(args.disturbance_torque or "0", "--disturbance-torque"))


def _practical_options(args) -> tuple:
    """``(loop, runs, pointing accuracy rad or None, rate stability or None)`` of ``homatt design``,
    checked before any design is made."""
    loop = _loop_specs(args)
    runs = DEFAULT_CHECK_RUNS if args.check is None else _one_number(args.check, "--check")
    if runs < 0 or runs != int(runs) or runs > 10**7:
        raise ValueError(f"--check takes a whole number of runs in [0, 10^7], got {args.check!r}")
    a = None if args.pointing_accuracy is None else np.radians(_one_number(args.pointing_accuracy,
                                                                           "--pointing-accuracy"))
    b = None if args.rate_stability is None else _one_number(args.rate_stability, "--rate-stability")
    specs_given = a is not None or b is not None
    if runs == 0 and specs_given:
        raise ValueError("--pointing-accuracy / --rate-stability need the check (--check N with N > 0)")
    if args.from_pd is not None or args.settling_time is not None:
        if specs_given:
            raise ValueError("--pointing-accuracy / --rate-stability choose the gains: they take neither --from-pd nor "
                             "--settling-time")
        if loop.digital_law == "auto":
            raise ValueError("--digital-law auto chooses within the design search; with --from-pd or --settling-time "
                             "give zoh or implicit")
    if args.reference is not None and specs_given:
        raise ValueError("--pointing-accuracy / --rate-stability: the practical guarantee is computed for pointing "
                         "and for reference bounds (--reference-rate, --reference-acceleration), not for --reference")
    return loop, int(runs), a, b, _adversary_runs(args)


def _adversary_runs(args) -> int:
    """``--adversary N``: the budget of the adversary's runs (0: none)."""
    n = DEFAULT_ADVERSARY_RUNS if args.adversary is None else _one_number(args.adversary, "--adversary")
    if n < 0 or n != int(n) or n > 10**6:
        raise ValueError(f"--adversary takes a whole number of runs in [0, 10^6], got {args.adversary!r}")
    return int(n)


def _with_practical(vd, args, loop, runs, a, b, adversary):
    """``vd`` with the practical guarantee of the loop as flown (``runs`` simulated runs), or the
    design for the real loop (the search of design_for_real_loop) unless the gains are fixed by
    --from-pd or --settling-time."""
    sp = vd.specs
    if runs == 0:
        vd.notes["practical_skipped"] = "--check 0"
        return vd
    if sp.reference_windows is not None:
        vd.notes["practical_skipped"] = ("computed for pointing and for reference bounds, and this design was made "
                                         "for one known reference")
        return vd
    if args.from_pd is not None or args.settling_time is not None:
        return replace(vd, practical=practical_guarantee(vd, loop, runs=runs, adversary=adversary))
    return design_for_real_loop(sp.inertia, sp.torque_limit, sp.max_angle, sp.max_rate, loop=loop,
                                pointing_accuracy=a, rate_stability=b, mu=args.mu, check_runs=runs,
                                certify=vd.certificate is not None, torque_margin=sp.torque_margin,
                                fixed_time=args.fixed_time, start=vd if args.mu is None else None,
                                adversary=adversary)


def _print_slews(vd, control_period: float) -> None:
    """``--compare``: the design's slews against bang-bang, a PD of the same budget, a saturated PD
    and Lee's controller (homatt.studies.slews)."""
    sp = vd.specs
    print(f"Slews of {np.degrees(sp.max_angle):.6g} deg (rest, and the set's largest rate away from the target), "
          f"zero-order hold at {control_period:g} s, time until |theta_e| stays below 0.01 deg:")
    for line in table_lines(compare_slews(vd, control_period=control_period), sp.time_optimal_bound):
        print(line)


def _cmd_design_specs(args) -> int:
    options = _practical_options(args)
    vd = _with_practical(_vehicle_design(args), args, *options)
    if args.save:
        output_dir(Path(args.save).parent if str(Path(args.save).parent) else ".", "--save folder")
        vd.save(args.save)
    if args.json:
        print(strict_json(vd.as_dict()))
    else:
        _print_vehicle_design(vd)
        if args.save:
            print(f"  saved to              {args.save}")
    if args.compare:
        _print_slews(vd, options[0].control_period)
    return 0


#: the loop as flown, for a slew: any of them makes --objective slew verify the plan in that loop
_SLEW_LOOP_OPTIONS = ("delay", "digital_law", "attitude_noise", "rate_noise", "inertia_uncertainty",
                      "disturbance_torque", "check", "adversary")
_SLEW_OPTIONS = ("inertia", "torque_limit", "max_angle", "control_period", "torque_margin", "save",
                 "start_rate") + _SLEW_LOOP_OPTIONS


def _cmd_design_slew(args) -> int:
    """``homatt design --objective slew``: the rest-to-rest slew of ``--max-angle`` about ``--slew-axis``
    planned as an eigenaxis profile and tracked by a certified design (homatt.studies.slew_plan),
    then flown once in the sampled loop."""
    if args.objective != "slew":
        raise ValueError(f"--objective must be 'settling' or 'slew', got {args.objective!r}")
    other = [f"--{k.replace('_', '-')}" for k in _SPEC_OPTIONS if k not in _SLEW_OPTIONS and getattr(args, k, None)
             is not None]
    other += [o for o, on in (("--fixed-time", args.fixed_time), ("--compare", args.compare)) if on]
    if other:
        raise ValueError(f"--objective slew takes --inertia, --torque-limit, --max-angle, --slew-axis, --start-rate, "
                         f"--tracking-angle, --tracking-rate, --control-period, --torque-margin, --save and the loop "
                         f"as flown (--delay, --digital-law, --attitude-noise, --rate-noise, --inertia-uncertainty, "
                         f"--disturbance-torque, --check, --adversary); not {', '.join(other)}")
    missing = [o for o, v in (("--inertia", args.inertia), ("--torque-limit", args.torque_limit),
                              ("--max-angle", args.max_angle)) if v is None]
    if missing:
        raise ValueError(f"--objective slew needs {', '.join(missing)}")
    J = _inertia_text(args.inertia)
    limit = _numbers(args.torque_limit, "--torque-limit")
    if len(limit) not in (1, 3):
        raise ValueError("--torque-limit takes one number or 3 (per body axis) [N m]")
    limit = np.array(limit if len(limit) == 3 else limit * 3, dtype=float)
    angle_deg = _one_number(args.max_angle, "--max-angle")
    if not 0.0 < angle_deg <= 180.0:
        raise ValueError(f"--max-angle must lie in (0, 180] deg for a slew, got {angle_deg:g}")
    angle = math.radians(angle_deg)
    h = _one_number(args.control_period or "0.01", "--control-period")
    J3 = J
    if args.slew_axis in (None, "worst"):
        name, axis = "worst", slew_axes(J3, limit, angle)["worst"]
    else:
        axis = np.array(_numbers(args.slew_axis, "--slew-axis"), dtype=float)
        if axis.shape != (3,) or not np.isfinite(axis).all() or np.linalg.norm(axis) == 0.0:
            raise ValueError(f"--slew-axis takes 3 numbers, not all 0 (or 'worst'), got {args.slew_axis!r}")
        name = args.slew_axis
    axis = axis / np.linalg.norm(axis)
    R_start = exp(-angle * axis)
    start_rate = _one_number(args.start_rate or "0", "--start-rate")
    plan_options = dict(start_rate=start_rate, control_period=h,
                        tracking_angle=math.radians(_one_number(args.tracking_angle or "0.0573", "--tracking-angle")),
                        tracking_rate=_one_number(args.tracking_rate or "1e-4", "--tracking-rate"),
                        torque_margin=_one_number(args.torque_margin or "0.05", "--torque-margin"), certify=True)
    flown = [k for k in _SLEW_LOOP_OPTIONS if getattr(args, k, None) is not None]
    practical = None
    if flown:
        loop = _loop_specs(args)
        if loop.digital_law == "auto":
            raise ValueError("--digital-law auto chooses within the pointing design's search; with --objective slew "
                             "give zoh, semi-implicit or implicit")
        runs = 64 if args.check is None else int(_one_number(args.check, "--check"))
        if runs < 1:
            raise ValueError(f"--check takes a whole number of runs >= 1 for a slew, got {args.check!r}")
        plan, practical = plan_slew_for_loop(J, limit, R_start, np.eye(3), loop, runs=runs,
                                             adversary=_adversary_runs(args), **plan_options)
        plan = replace(plan, design=replace(plan.design, practical=practical))
    else:
        plan = plan_slew(J, limit, R_start, np.eye(3), **plan_options)
    vd, ref = plan.design, plan.reference
    T = math.ceil(2.0 * plan.completion_bound / h) * h
    res = homatt_simulate(vd.controller(), J3, ref, R_start, start_rate * axis, T, dt=h / 4.0, control_period=h,
                          monitor=None)
    settled = stays_below_from(res.time, rotation_angle(log(res.R)), math.radians(0.01))
    peak = np.abs(res.torque).max(axis=0)
    if args.save:
        output_dir(Path(args.save).parent if str(Path(args.save).parent) else ".", "--save folder")
        atomic_write_text(args.save, strict_json(plan.file_dict()) + "\n")
    g = vd.guarantee
    start = "rest" if start_rate == 0.0 else f"{start_rate:g} rad/s about the axis"
    print(f"Planned slew of {angle_deg:g} deg about {name} = {np.round(axis, 6).tolist()} (body axes), from {start} "
          f"to rest, eigenaxis bang-bang profile:")
    print(f"  profile acceleration  {ref.alpha:.6g} rad/s^2 = {plan.share:g} x the eigenaxis limit "
          f"{plan.eigenaxis_acceleration:.6g}")
    print(f"  profile duration      {ref.duration:.6g} s   (eigenaxis bang-bang at the limit: "
          f"{plan.bang_bang_time:.6g} s, ratio {ref.duration / plan.bang_bang_time:.3f})")
    print(f"  tracking design       u_hom mu = {_num(vd.design.mu)}, K1 = {_num(vd.design.K1[0, 0])} I, "
          f"k2 = {_num(vd.design.k2)}, epsilon = {_num(vd.design.epsilon)}")
    print(f"  tracking set          |theta_e(0)| <= {math.degrees(vd.specs.max_angle):.6g} deg, "
          f"|omega_e(0)| <= {vd.specs.max_rate:g} rad/s from the profile's start")
    status = "certified (interval arithmetic)" if vd.certified else "NOT certified"
    print(f"  on target by          {plan.completion_bound:.6g} s   ({status}; continuous-time loop of Theorem 3, "
          f"tracking settled by {g.settling_time_bound:.6g} s)")
    print(f"  torque bound          {_fmt_list(g.torque_bound)} N m (limit {_fmt_list(limit)}; {status}, "
          f"feed-forward included)")
    when = (f"for good after {settled:.4g} s ({settled / plan.bang_bang_time:.3f} x bang-bang)" if math.isfinite(settled)
            else f"not reached by {T:.4g} s (the period is long for this slew; a lower --tracking-angle is no help, a "
                 f"shorter control period is)")
    print(f"  simulated, ZOH {h:g} s  |theta_e| < 0.01 deg {when}, peak torque {_fmt_list(peak)} N m "
          f"({(peak / limit).max():.2f} of the limit; measured, one nominal run)")
    over = peak / np.asarray(g.torque_bound)
    if (over > 1.0).any():
        print(f"  note                  the sampled loop's peak is {100 * (over.max() - 1):.1f} % above the "
              f"continuous-time bound on axis {int(np.argmax(over)) + 1}: that bound is for the continuous loop; the "
              f"plan keeps the sampled peak within the limit (shares whose nominal slew exceeds it are refused)")
    if practical is not None:
        lp = practical.loop
        print(f"The slew as flown: h = {_num(lp.control_period)} s ({lp.digital_law}"
              + (", one period of delay" if lp.delay else "") + f"), noise <= {_num(lp.attitude_noise)} rad / "
              f"{_num(lp.rate_noise)} rad/s per component, inertia +-{_num(100 * lp.inertia_uncertainty)} %, "
              f"disturbance <= {_num(lp.disturbance_torque)} N m, saturation at the limit")
        for line in practical.lines():
            print(line.replace("time to both         ", "on target (both) by  "))
    if args.save:
        print(f"  saved to              {args.save}   (homatt certify rechecks it)")
    return 0


def _fmt_list(x) -> str:
    return "[" + ", ".join(f"{float(v):.4g}" for v in np.ravel(x)) + "]"


def _vehicle_design(args):
    """The VehicleDesign of ``homatt design``'s specs options (shared with ``homatt export-c``)."""
    missing = [o for o, v in (("--inertia", args.inertia), ("--torque-limit", args.torque_limit),
                              ("--max-angle", args.max_angle)) if v is None]
    if missing:
        raise ValueError(f"a design from specs needs {', '.join(missing)} (with --inertia, --torque-limit, --max-angle)")
    limit = _numbers(args.torque_limit, "--torque-limit")
    if len(limit) not in (1, 3):
        raise ValueError("--torque-limit takes one number or 3 (per body axis) [N m]")
    common = dict(
        inertia=_inertia_text(args.inertia), torque_limit=limit if len(limit) == 3 else limit[0],
        max_angle=np.radians(_one_number(args.max_angle, "--max-angle")),
        max_rate=_one_number(args.max_rate or "0", "--max-rate"),
        reference_rate=_one_number(args.reference_rate or "0", "--reference-rate"),
        reference_acceleration=_one_number(args.reference_acceleration or "0", "--reference-acceleration"),
        control_period=_one_number(args.control_period or "0.001", "--control-period"),
        torque_margin=_one_number(args.torque_margin or "0.05", "--torque-margin"),
    )
    if not 0.0 <= np.degrees(common["max_angle"]) <= 180.0:
        raise ValueError(f"--max-angle must lie in [0, 180] degrees, got {np.degrees(common['max_angle']):g}")
    if args.reference is not None:
        if args.reference != "paper":
            raise ValueError(f"--reference takes 'paper' (Section 5's omega_d over [0, 10] s), got {args.reference!r}")

        common.update(reference=paper_reference(horizon=12.0), reference_horizon=10.0)
    mu = None if args.mu is None else args.mu
    if args.from_pd is not None:
        gains = _numbers(args.from_pd, "--from-pd")
        if len(gains) != 2:
            raise ValueError(f"--from-pd takes KP,KD (u = -KP theta_e - KD omega_e), got {args.from_pd!r}")
        if args.fixed_time or args.settling_time is not None:
            raise ValueError("--from-pd keeps the PD's gains: it takes neither --fixed-time nor --settling-time")
        vd = design_from_pd(gains[0], gains[1], mu=mu, **common)
    else:
        T = None if args.settling_time is None else _one_number(args.settling_time, "--settling-time")
        vd = design_for_vehicle(settling_time=T, mu=mu, fixed_time=args.fixed_time, mu1=args.mu1, **common)
    if args.reference is not None:
        vd.notes["reference"] = args.reference  # homatt verify --design rebuilds it by this name
    return vd


def _cmd_export_c(args) -> int:
    if args.rate_law is not None:
        others = [o for o, v in (("--design", args.design), ("--max-angle", args.max_angle), ("--integral", args.integral),
                                 ("--fixed-time", args.fixed_time), ("--inertia", args.inertia),
                                 ("--torque-limit", args.torque_limit)) if v]
        if others:
            raise ValueError(f"--rate-law exports the cascade's rate-setpoint law alone; it takes no {', '.join(others)}")
        values = _numbers(args.rate_law, "--rate-law")
        if len(values) not in (2, 3):
            raise ValueError(f"--rate-law takes GAIN,MU[,RATE_LIMIT] (rad/s per rad^(1+mu), degree in [-1, 0], rad/s), "
                             f"got {args.rate_law!r}")
        law = HomogeneousRateLaw(*values)
        weight = _one_number("1" if args.yaw_weight is None else args.yaw_weight, "--yaw-weight")
        out = export_c(law, args.out, single=args.float32, yaw_weight=weight)
        print(f"homatt export-c: {'float' if args.float32 else 'double'} library for the rate-setpoint law "
              f"(homatt_rate_setpoint, gain {law.gain:g}, mu {law.mu:g}, rate limit {law.rate_limit:g} rad/s, yaw weight "
              f"{weight:g}) -> {out} (make -C {out} test)")
        return 0
    if args.yaw_weight is not None:
        raise ValueError("--yaw-weight belongs to --rate-law")
    saved = load_design(args.design) if args.design is not None else None
    if isinstance(saved, SavedIntegralDesign):
        # a saved homogeneous PID (homatt design --integral --save): its gains, period and limits
        if args.integral or args.max_angle is not None:
            raise ValueError(f"--design {args.design} is an integral design: it takes no --integral or --max-angle")
        controller = saved.controller()
        J = _inertia_text(args.inertia) if args.inertia is not None else (
            saved.inertia if saved.inertia is not None else INERTIA)
        limit = np.broadcast_to(np.asarray(_numbers(args.torque_limit, "--torque-limit"), float), (3,)) \
            if args.torque_limit is not None else saved.torque_limit
        out = export_c(controller, args.out, np.asarray(J, float).reshape(3, 3), limit, single=args.float32)
        print(f"homatt export-c: {'float' if args.float32 else 'double'} library for u_hom_pi of {args.design} "
              f"(homatt_pi_torque, control period {controller.control_period:g} s) -> {out} (make -C {out} test)")
        return 0
    if args.integral:
        others = [o for o, v in (("--design", args.design), ("--max-angle", args.max_angle), ("--fixed-time", args.fixed_time))
                  if v]
        if others:
            raise ValueError(f"--integral exports the homogeneous PID of --from-pid; it takes no {', '.join(others)}")
        controller, J, limit = _integral_controller(args)
        J = INERTIA if J is None else J
        out = export_c(controller, args.out, np.asarray(J, float).reshape(3, 3), limit, single=args.float32)
        print(f"homatt export-c: {'float' if args.float32 else 'double'} library for u_hom_pi (homatt_pi_torque, "
              f"control period {controller.control_period:g} s) -> {out} (make -C {out} test)")
        return 0
    period = None
    if args.design is not None:
        if isinstance(saved, PlannedSlew):  # the tracking design and its profile (homatt_slew_reference)
            others = [o for o, v in (("--inertia", args.inertia), ("--torque-limit", args.torque_limit),
                                     ("--max-angle", args.max_angle), ("--fixed-time", args.fixed_time)) if v]
            if others:
                raise ValueError(f"--design {args.design} is a planned slew with its own body and limit; it takes no "
                                 f"{', '.join(others)}")
            out = export_c(saved, args.out, single=args.float32)
            print(f"homatt export-c: {'float' if args.float32 else 'double'} library for the planned slew of "
                  f"{args.design} (homatt_slew_reference + homatt_torque, {math.degrees(saved.reference.angle):.6g} deg in "
                  f"{saved.reference.duration:.6g} s) -> {out} (make -C {out} test)")
            return 0
        vd = saved
        if vd.practical is not None and vd.practical.loop.digital_law != "zoh":
            raise ValueError(f"--design {args.design}: its practical guarantee is for the {vd.practical.loop.digital_law} "
                             f"digital law, which the C library does not have (it holds u_hom / u_fxt over the period); "
                             f"design it with --digital-law zoh to export a law its guarantee covers")
        design, inertia, limit = vd.design, vd.specs.inertia, vd.specs.torque_limit
        period = vd.practical.loop.control_period if vd.practical is not None else vd.specs.control_period
    elif args.max_angle is not None:
        vd = _vehicle_design(args)
        design, inertia, limit = vd.design, vd.specs.inertia, vd.specs.torque_limit
        period = vd.specs.control_period
    else:
        K1 = _gain_from_text(args.k1)
        mu = "-1/3" if args.mu is None else args.mu
        design = design_fixed_time(args.mu1, mu, K1, args.k2, args.epsilon) if args.fixed_time else \
            design_attitude(mu, K1, args.k2, args.epsilon)
        inertia = INERTIA if args.inertia is None else _inertia_text(args.inertia)
        limit = None if args.torque_limit is None else _numbers(args.torque_limit, "--torque-limit")
        if limit is not None and len(limit) not in (1, 3):
            raise ValueError("--torque-limit takes one number or 3 (per body axis) [N m]")
        if limit is not None and len(limit) == 1:
            limit = limit[0]
    out = export_c(design, args.out, np.asarray(inertia, float).reshape(3, 3), limit, single=args.float32,
                   control_period=period)
    print(f"homatt export-c: {'float' if args.float32 else 'double'} library for "
          f"{'u_fxt' if hasattr(design, 'mu1') else 'u_hom'} -> {out} (make -C {out} test)")
    return 0


def _cmd_certify(args) -> int:
    data = read_json(args.design, "design file")
    saved = design_from_file_data(data, args.design)
    if isinstance(saved, SavedIntegralDesign):  # design --integral --save
        design = saved.design
        cert = certify_integral_chain(design, rho_claimed=design.rho)
        if args.json:
            print(strict_json(cert.as_dict()))
        else:
            print(f"homatt certify {args.design}: the homogeneous PID's chain "
                  f"{'certified' if cert.passed else 'NOT certified'} ({cert.method}; the attitude system is not, "
                  f"and the file's verified time and accuracy rest on simulated runs this command does not rerun)")
            for c in cert.conditions:
                lo, hi = c["interval"]
                print(f"  {'pass' if c['passed'] else 'FAIL'}  {c['name']:24s} [{lo:.10g}, {hi:.10g}]  {c['statement']}")
        return 0 if cert.passed else 1
    vd = VehicleDesign.load(args.design, certify=True)
    cert = vd.certificate
    conditions = list(cert.conditions)
    if isinstance(data, dict) and "slew" in data:  # homatt design --objective slew --save: the plan's own claims
        conditions += plan_conditions(data, cert)
    passed = all(c["passed"] for c in conditions)
    if args.json:
        print(strict_json(dict(cert.as_dict(), conditions=conditions, passed=passed)))
    else:
        print(f"homatt certify {args.design}: {'certified' if passed else 'NOT certified'} ({cert.method})")
        for c in conditions:
            lo, hi = c["interval"]
            print(f"  {'pass' if c['passed'] else 'FAIL'}  {c['name']:24s} [{lo:.10g}, {hi:.10g}]  {c['statement']}")
        if vd.practical is not None:
            print(f"  not covered             the practical guarantee ({vd.practical.method} by simulation and an "
                  f"adversary's search; homatt verify --design {args.design} --practical reruns it)")
    return 0 if passed else 1


def _cmd_design_integral(args) -> int:
    """``homatt design --integral``: the homogeneous PID of ``--from-pid KP,KI,KD`` (docs/integral.md),
    with the anti-windup limit of the vehicle's actuator when ``--inertia`` and ``--torque-limit``
    are given; prints the design and the scenario's ``[controller]`` table."""
    specs = ("inertia", "torque_limit", "control_period", "max_angle", "max_rate", "disturbance_torque", "check",
             "pointing_accuracy", "save")
    other = [f"--{k.replace('_', '-')}" for k in _SPEC_OPTIONS if k not in specs and getattr(args, k, None) is not None]
    other += [o for o, on in (("--fixed-time", args.fixed_time), ("--compare", args.compare)) if on]
    if other:
        raise ValueError(f"--integral takes the PID (--from-pid, --mu, --integral-limit, --windup-limit) or the specs "
                         f"(--inertia, --torque-limit, --max-angle, --max-rate, --disturbance-torque, --control-period, "
                         f"--pointing-accuracy, --check); not {', '.join(other)}")
    vehicle = None
    if args.max_angle is not None:
        if args.from_pid is not None or args.integral_limit is not None or args.windup_limit is not None:
            raise ValueError("--max-angle designs the PID from the vehicle's specs: it takes no --from-pid, "
                             "--integral-limit or --windup-limit")
        missing = [o for o, v in (("--inertia", args.inertia), ("--torque-limit", args.torque_limit)) if v is None]
        if missing:
            raise ValueError(f"an integral design from specs needs {', '.join(missing)}")
        J = _inertia_text(args.inertia)
        limit = _numbers(args.torque_limit, "--torque-limit")
        vehicle = design_integral_for_vehicle(
            J, limit if len(limit) == 3 else limit[0],
            math.radians(_one_number(args.max_angle, "--max-angle")), _one_number(args.max_rate or "0", "--max-rate"),
            _one_number(args.disturbance_torque or "0", "--disturbance-torque"),
            control_period=_one_number(args.control_period or "0.01", "--control-period"), mu=args.mu,
            accuracy=math.radians(_one_number(args.pointing_accuracy or "0.01", "--pointing-accuracy")),
            runs=int(_one_number(args.check or "64", "--check")))
        controller = vehicle.controller
    elif any(getattr(args, k) is not None for k in ("disturbance_torque", "check", "pointing_accuracy", "max_rate")):
        raise ValueError("--disturbance-torque, --max-rate, --pointing-accuracy and --check belong to a design from "
                         "specs: give --max-angle (with --inertia and --torque-limit)")
    else:
        controller, _, _ = _integral_controller(args)
    design, period = controller.design, controller.control_period
    table = [f"[controller]", 'type = "u_hom_pi"', f'mu = {design.mu!r}', f"ki = {design.ki!r}", f"kp = {design.kp!r}",
             f"kd = {design.kd!r}"]
    table += [f"{name} = {value!r}" for name, value in (("integral_limit", design.integral_limit),
                                                       ("windup_limit", design.windup_limit)) if math.isfinite(value)]
    # the chain's inequalities in interval arithmetic, where python-flint is installed
    try:
        cert = certify_integral_chain(design)
    except ImportError:
        cert = None
    if args.save:
        saved = replace(design, rho=cert.rho["chain"]) if cert is not None and cert.passed else design
        J_saved = vehicle.base.specs.inertia if vehicle is not None else (
            None if args.inertia is None else _inertia_text(args.inertia))
        limit_saved = vehicle.base.specs.torque_limit if vehicle is not None else (
            None if args.torque_limit is None else np.broadcast_to(
                np.asarray(_numbers(args.torque_limit, "--torque-limit"), float), (3,)))
        SavedIntegralDesign(saved, period, None if J_saved is None else np.asarray(J_saved, float).reshape(3, 3),
                            None if limit_saved is None else np.array(limit_saved, float),
                            None if vehicle is None else vehicle.summary(),
                            None if cert is None else cert.as_dict()).save(Path(args.save))
    if args.json:
        extra = {} if vehicle is None else {"verified": vehicle.summary()}
        print(strict_json(dict(design.summary(), control_period=period, scenario="\n".join(table),
                               chain_certificate=None if cert is None else cert.as_dict(), **extra)))
        return 0
    print(f"homatt design --integral: the homogeneous PID (docs/integral.md), mu = {design.mu:g}")
    if vehicle is not None:
        base = vehicle.base
        print(f"  from the vehicle's u_hom K1 = {float(np.linalg.eigvalsh(np.atleast_2d(base.design.K1))[-1]):.4g} "
              f"(largest gain), "
              f"k2 = {base.design.k2:.4g} (certified over the set), time-scaled by {vehicle.time_scale:g}")
    print(f"  PID on the unit sphere  kp = {design.kp:.6g}, ki = {design.ki:.6g}, kd = {design.kd:.6g}")
    print(f"  chain rate rho          {design.rho:.6g} (lpc2hpc's LMI for the linear chain)")
    print(f"  anti-windup             integral limit {design.integral_limit:g} rad s, no integration while "
          f"max |u_i| > {design.windup_limit:g} rad/s^2")
    if cert is None:
        print("  chain                   not certified here (python-flint missing: pip install \"homatt[certify]\")")
    else:
        print(f"  chain                   {'certified' if cert.passed else 'NOT certified'} in interval arithmetic: "
              f"rho >= {cert.rho['chain']:.6g} along the linear chain (not the attitude system)")
    if vehicle is None:
        print("  guarantee               verified by simulation only: zero steady error under constant torques "
              "(docs/integral.md); the attitude system is not certified")
    else:
        v = vehicle
        print(f"  verified on {v.runs} runs  every run within {math.degrees(v.accuracy):g} deg for good from "
              f"{v.time_to_accuracy:.4g} s (the set's corners and random errors, each under a constant torque of "
              f"{v.disturbance_torque:g} N m in another direction, {period:g} s hold, saturation); not certified")
        print(f"  peak torque             ({', '.join(f'{x:.3g}' for x in v.peak_torque)}) N m"
              + ("  (the limit: saturation is used)" if np.any(v.peak_torque >= np.asarray(base.specs.torque_limit) * (1 - 1e-9)) else ""))
        print("  time scales tried       " + ", ".join(
            f"{s:g}: {'never' if not math.isfinite(t) else f'{t:.3g} s'} (peak {p:.2f} of the limit)" for s, t, p in v.tried))
    print(f"  scenario (control_period = {period:g} s):")
    for line in table:
        print(f"    {line}")
    if args.save:
        print(f"  saved to                {args.save} (homatt certify rechecks the chain)")
    return 0


def _integral_controller(args):
    """``(HomogeneousIntegralController, inertia or None, torque limit or None)`` of the integral
    options (``homatt design --integral``, ``homatt export-c --integral``)."""
    ki, kp, kd = DEFAULT_PID[0], DEFAULT_PID[1], DEFAULT_PID[2]
    if args.from_pid is not None:
        gains = _numbers(args.from_pid, "--from-pid")
        if len(gains) != 3:
            raise ValueError(f"--from-pid takes KP,KI,KD (u = -KP theta_e - KI int theta_e - KD omega_e), "
                             f"got {args.from_pid!r}")
        kp, ki, kd = gains
    windup, J, limit = math.inf, None, None
    if args.inertia is not None:
        J = _inertia_text(args.inertia)
    if args.torque_limit is not None:
        limit = np.broadcast_to(np.asarray(_numbers(args.torque_limit, "--torque-limit"), float), (3,))
    if args.windup_limit is not None:
        windup = _one_number(args.windup_limit, "--windup-limit")
    elif (J is None) != (limit is None):
        raise ValueError("the actuator's anti-windup limit needs both --inertia and --torque-limit")
    elif J is not None:
        # the largest virtual control every axis can deliver: |(J u)_i| <= |J_i| |u| <= limit_i
        windup = float(np.min(limit / np.linalg.norm(J, axis=1)))
    limit_z = math.inf if args.integral_limit is None else _one_number(args.integral_limit, "--integral-limit")
    design = design_integral("-1/5" if args.mu is None else args.mu, ki, kp, kd, limit_z, windup)
    period = _one_number(args.control_period or "0.001", "--control-period")
    return HomogeneousIntegralController(design, period), J, limit


def _cmd_design(args) -> int:
    if args.integral:
        return _cmd_design_integral(args)
    if args.objective != "settling":
        return _cmd_design_slew(args)
    slew_only = [f"--{k.replace('_', '-')}" for k in ("slew_axis", "start_rate", "tracking_angle", "tracking_rate")
                 if getattr(args, k) is not None]
    if slew_only:
        raise ValueError(f"{', '.join(slew_only)} only with --objective slew")
    if any(getattr(args, k) is not None for k in _SPEC_OPTIONS if k != "save") or args.save:
        return _cmd_design_specs(args)
    if args.compare:
        raise ValueError("--compare simulates a design from specs: give --inertia, --torque-limit, --max-angle")
    if args.mu is None:
        args.mu = "-1/3"

    K1 = _gain_from_text(args.k1)
    xi0 = np.array(_numbers(args.xi0, "--xi0")) if args.xi0 else initial_error()
    if xi0.shape != (6,):
        raise ValueError("--xi0 takes 6 comma-separated numbers: theta_e (3), omega_e (3)")
    if args.fixed_time:
        fx = design_fixed_time(args.mu1, args.mu, K1, args.k2, args.epsilon)
        out = fx.summary()
        if args.json:
            print(strict_json(out))
            return 0
        how = " (chosen by homatt: minimises the bound)" if fx.epsilon_chosen else ""
        print(f"Fixed-time controller (Corollary 2), mu1 = {_num(fx.mu1)} (outside xi^T P xi = 1), "
              f"mu2 = {_num(fx.mu2)} (inside)")
        print("  P =\n" + _matrix_text(fx.P))
        print(f"  epsilon               {_num(fx.epsilon)}{how}")
        print(f"  rho_tilde_1           {_num(fx.outer.rho)}   (degree mu1)")
        print(f"  rho_tilde_2           {_num(fx.inner.rho)}   (degree mu2)")
        print(f"  fixed-time bound [s]  {_num(fx.fixed_time_bound)}   (1/(-rho2 mu2) + 1/(rho1 mu1), any xi(0))")
        return 0
    d = design_attitude(args.mu, K1, args.k2, args.epsilon)
    level = args.level
    if d.mu < 0:
        bound = d.settling_time_bound(xi0)
        bound_name = "settling time bound [s]"
    else:
        level = 1e-3 if level is None else parse_number(level, "--level")
        bound = d.time_to_level(xi0, level)
        bound_name = f"time to ||xi||_d <= {level:g} [s]"
    out = d.summary()
    out.update(
        {
            "xi0": xi0.tolist(),
            "homogeneous_norm_xi0": float(d.norm(xi0)),
            "settling_time_bound": float(bound),
            "bound_kind": bound_name,
        }
    )
    paper = (
        abs(d.mu + 1 / 3) < 1e-12
        and np.allclose(d.K1, 12 * np.eye(3))
        and d.k2 == 6
        and abs(d.epsilon - 0.05) < 1e-15
        and not args.xi0
    )
    if paper:
        out["paper_printed"] = {"rho": PRINTED_RHO, "settling_time_bound": PRINTED_SETTLING_TIME}
    if args.json:
        print(strict_json(out))
        return 0
    print(f"Homogeneous attitude controller (Theorem 3), mu = {_num(d.mu)}, k2 = {_num(d.k2)}")
    print("  K1 =\n" + _matrix_text(d.K1))
    print("  G_d =\n" + _matrix_text(d.G_d))
    print("  P =\n" + _matrix_text(d.P))
    how = " (chosen by homatt: maximises rho)" if d.epsilon_chosen else ""
    print(f"  epsilon               {_num(d.epsilon)}{how}")
    print(f"  epsilon_mu            {_num(d.epsilon_mu)}")
    print(f"  epsilon_tilde         {_num(d.epsilon_tilde)}")
    print(f"  c                     {_num(d.c)}   (max lambda_max(J_r^-1 + J_r^-T), computed)")
    print(f"  rho_tilde             {_num(d.rho)}" + (f"   (paper prints {PRINTED_RHO})" if paper else ""))
    print(f"  xi0                   [{', '.join(_num(v) for v in xi0)}]")
    print(f"  ||xi0||_d             {_num(d.norm(xi0))}")
    print(f"  {bound_name:22s}  {_num(bound)}" + (f"   (paper prints {PRINTED_SETTLING_TIME} s)" if paper else ""))
    return 0


def _cmd_reproduce(args) -> int:
    reproduce(
        out_dir=args.out, seeds=args.seeds, t_final=args.t_final, progress=not args.quiet,
        sampling=args.sampling,
    )
    return 0


def _cmd_verify_practical(args) -> int:
    """``homatt verify --design FILE --practical``: the saved design's practical guarantee rechecked
    on --samples new runs in chunks on Dask, then by an adversary of another seed; exit 1 if a run
    or the adversary exceeds a bound.  A saved slew plan is rechecked by the adversary alone,
    flying the plan's profile."""
    if args.design is None:
        raise ValueError("--practical rechecks a saved design's practical guarantee: give --design FILE")
    data = read_json(args.design, "design file")
    vd = VehicleDesign.load(args.design)
    if vd.practical is None:
        raise ValueError(f"{args.design} has no practical guarantee (design it with the loop's specs: homatt design "
                         "... --control-period H --attitude-noise ... --save FILE)")
    g = vd.practical
    reference = plan_reference(data, args.design)
    bad = 0
    if reference is not None:
        out = args.out or default_folder("verify-practical", {"design": data, "seed": args.seed + 1})
        output_dir(out, "verify output folder")
        print(f"homatt verify: the practical guarantee of the slew plan {args.design} ({g.method} on "
              f"{g.checked['runs']} runs): its sampled runs are the plan's check; the adversary flies the profile")
    else:
        out = args.out or default_folder("verify-practical", practical_settings(vd, args.samples, args.seed + 1,
                                                                                args.chunk_size))
        v = run_practical_verification(vd, args.samples, out, seed=args.seed + 1, chunk_size=args.chunk_size,
                                       workers=args.workers, scheduler=args.scheduler,
                                       scheduler_timeout=args.scheduler_timeout, progress=not args.quiet,
                                       overwrite=args.overwrite)
        bad = v["time_violations"] + v["torque_violations"] + v["diverged"]
        print(f"homatt verify: the practical guarantee of {args.design} ({g.method} on {g.checked['runs']} runs) on "
              f"{v['runs']} new runs (seed {v['seed']}, {v['chunks']} chunks, {v['wall_time_s']:.1f} s) -> {out}: "
              + ("no run exceeds a bound" if not bad else f"{bad} violation(s)"))
        r = v["ratios"]
        print(f"  pointing accuracy {np.degrees(g.attitude_accuracy):.4g} deg: worst "
              f"{np.degrees(v['worst_attitude_error']):.4g} (bound / worst {r['attitude']:.3g})")
        print(f"  rate stability    {g.rate_accuracy:.4g} rad/s: worst {v['worst_rate_error']:.4g} (bound / worst "
              f"{r['rate']:.3g})")
        print(f"  time to both      {g.time_to_accuracy:.6g} s: latest {v['worst_time']:.6g} s, {v['time_violations']} "
              f"run(s) outside after it (bound / worst {r['time']:.3g})")
        print(f"  peak torque       [{', '.join(f'{x:.4g}' for x in g.torque_bound)}] N m: measured "
              f"[{', '.join(f'{x:.4g}' for x in v['peak_torque'])}], {v['torque_violations']} run(s) above")
    n = _adversary_runs(args)
    if n == 0:
        print("  adversary         not run (--adversary 0)")
        return 1 if bad else 0
    f = falsify_guarantee(vd, n, seed=args.seed + 1, reference=reference)
    r = f["ratios"]
    broken = [k for k, x in r.items() if not x <= 1.0] + (["divergence"] if f["diverged"] else [])
    print(f"homatt verify: an adversary of {f['runs']} runs (differential evolution over square-wave, sinusoidal, "
          f"switched and impulse-response noise, switching disturbances, inertias and starts; seed {f['seed']}): "
          + ("no bound broken" if not broken else f"broken: {', '.join(broken)}"))
    w = f["adversary"]["worst"]
    for k, label in (("attitude", "pointing accuracy"), ("rate", "rate stability"), ("time", "time to both")):
        print(f"  {label:<17} worst / bound {r[k]:.3g} (search {w[k]['search']})")
    print(f"  {'peak torque':<17} worst / bound {r['torque']:.3g}")
    (Path(out) / "adversary.json").write_text(strict_json(f) + "\n")
    return 1 if (bad or broken) else 0


def _cmd_verify(args) -> int:
    if args.practical:
        return _cmd_verify_practical(args)
    summary = run_verification(
        samples=args.samples, out=args.out, controller=args.controller, workers=args.workers,
        scheduler=args.scheduler, chunk_size=args.chunk_size, seed=args.seed, omega_max=args.omega_max,
        t_final=args.t_final, progress=not args.quiet, overwrite=args.overwrite,
        scheduler_timeout=args.scheduler_timeout, design=args.design, tolerance=args.tolerance,
    )
    out = args.out or default_out(summary["settings"])
    for line in summary_lines(summary, out):
        print(line)
    return 0


def _cmd_compile(args) -> int:
    start = time.perf_counter()
    jobs = args.jobs
    if jobs is not None and jobs < 1:
        raise ValueError(f"--jobs must be an integer >= 1, got {jobs}")
    print(f"homatt compile: {len(GROUPS)} groups of kernels ({', '.join(GROUPS)}) "
          f"in {jobs or min(len(GROUPS), os.cpu_count() or 1)} processes ...", flush=True)
    compile_kernels(jobs, report=lambda name, seconds: print(f"  {name}: {seconds:.1f} s", flush=True))
    print(f"homatt compile: done in {time.perf_counter() - start:.1f} s (cached for every later process)")
    return 0


#: the paragraph each ``homatt SUB --help`` opens with
DESCRIPTIONS = {
    "compile": "Compiles the numba kernels of every built-in controller, disturbance, sensor and sampling mode "
               "into the kernel cache, in parallel, so that the first run of any command (and every Dask worker "
               "on this machine) loads them instead of compiling. Only needed once per installation and after "
               "an upgrade; editing one module later recompiles only the kernels that depend on it.",
    "design": "Prints the gains and guarantees of a homogeneous attitude controller. From gains (--mu, --k1, "
              "--k2, --epsilon): Theorem 3's epsilon bounds, rho and the settling-time bound of an initial error "
              "(--xi0), or Corollary 2's with --fixed-time. From a vehicle's specs (--inertia, --torque-limit, "
              "--max-angle, optionally --max-rate, --settling-time, a moving reference): the fastest certified "
              "design whose torque stays within the limit over the whole initial set, checked in interval "
              "arithmetic; --save writes it for homatt certify, verify and export-c.",
    "export-c": "Writes the controller as a dependency-free C99 library (no malloc, only <math.h>) with the design "
                "in a generated header and a test that make test runs against torques homatt computed.",
    "certify": "Rechecks a saved design (homatt design --save) in 128-bit interval arithmetic: every condition of "
               "Theorem 3, the initial set's level, the settling-time and torque bounds the file prints. Exits 1 "
               "if a condition fails.",
    "reproduce": "Runs the paper's Section 5 -- u_hom, u_1, u_2, u_fxt and Lee's controller in Case 1 and Case 2 "
                 "(noise and delta_2 under both readings, several seeds), once freely and once saturated at the "
                 "paper's 0.5 N m -- and writes Table 1 next to the paper's, Figs. 1-3, the claims checked one by "
                 "one and summary.json.",
    "simulate": "Runs one's own closed loop from a TOML scenario (--template prints a commented one: plant, "
                "initial state, reference, controller or a design from specs, noise, perturbations, saturation) "
                "and writes the trajectories, figures and a summary that says when a printed bound applies.",
    "sampling": "Sweeps the control period: the floor of |xi|, the torque chattering and the energy of the explicit "
                "(zero-order hold) and implicit digital laws against h, with the slopes homogeneity predicts; on "
                "a Dask cluster, resumable.",
    "robustness": "Sweeps the size of each perturbation (constant and random torques, measurement noise, delta_2 "
                  "in both readings) per controller and fits the slope of the steady error against the "
                  "prediction of homogeneity (Theorem 4); on a Dask cluster, resumable.",
    "verify": "Checks Theorem 3 (or Corollary 2, or a saved design's bounds) by simulation on many initial errors "
              "sampled over the ball |theta_e| <= pi (with the shell near pi) and |omega_e| <= omega_max: every "
              "loop must settle within its bound with its norm never increasing; on a Dask cluster, one Parquet "
              "file per chunk, resumable bit for bit.",
}


def _cmd_simulate(args) -> int:
    if args.template:
        print(TEMPLATE, end="")
        return 0
    if args.scenario is None:
        raise ValueError("give a scenario file (homatt simulate SCENARIO.toml), or --template to print one")
    summary = run_scenario(Path(args.scenario), out=args.out, progress=not args.quiet, design=args.design)
    for line in scenario_summary_lines(summary, args.out):
        print(line)
    return 0


def _cmd_sampling(args) -> int:
    summary = run_sampling_study(out=args.out, quick=args.quick, seeds=args.seeds, workers=args.workers,
                                 scheduler=args.scheduler, scheduler_timeout=args.scheduler_timeout,
                                 progress=not args.quiet, overwrite=args.overwrite)
    out = args.out or default_folder("sampling", sampling_settings(args.quick, args.seeds))
    print(f"homatt sampling: {summary['closed_loops']} closed loops in {summary['wall_time_s']:.1f} s -> {out}")
    for r in summary["slopes"]:
        if r["scenario"] == "constant":
            fitted = "no floor law" if r["slope"] != r["slope"] else f"floor ~ h^{r['slope']:.2f} +- {r['ci95']:.2f}"
            print(f"  {r['controller']:>16}: floor at 1 ms {r['floor_at_1ms']:.2g}, {fitted}")
    print(f"  table of floors vs h: {out}/floors.md; figure {out}/sampling.png")
    return 0


def _cmd_robustness(args) -> int:
    degrees = None if args.degrees is None else [d.strip() for d in args.degrees.split(",") if d.strip()]
    summary = run_robustness(
        out=args.out, quick=args.quick, seeds=args.seeds, points=args.points, t_final=args.t_final,
        window_start=args.window_start, degrees=degrees, workers=args.workers, scheduler=args.scheduler,
        scheduler_timeout=args.scheduler_timeout, chunk_size=args.chunk_size, progress=not args.quiet,
        overwrite=args.overwrite,
    )
    out = args.out or default_folder("robustness", robustness_settings(
        args.quick, args.seeds, args.points, args.t_final, args.window_start, degrees, args.chunk_size))
    print(f"homatt robustness: {summary['closed_loops']} closed loops in {summary['wall_time_s']:.1f} s "
          f"({summary['diverged']} diverged) -> {out}")
    for d in summary.get("diverged_runs", []):
        print(f"  diverged: {d['controller']}, {d['kind']}, {d['runs']} run(s), amplitude "
              f"{d['amplitude_min']:.3g}-{d['amplitude_max']:.3g}: {d['why']}")
    for r in summary["slopes"]:
        if r["quantity"] == "xi" and r["kind"] in ("torque_random", "noise"):
            fitted = f"{r['slope']:.3f} +- {r['ci95']:.3f}" if r["slope"] == r["slope"] else "too few points"
            print(f"  {r['controller']:>15} {r['kind']:<16} slope {fitted} (predicted {r['predicted']:.3f})")
    print(f"  all slopes: {out}/summary.md, {out}/slopes.csv; figure {out}/robustness.png")
    return 0


class _DefaultsFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default, unless its help already says what the default is."""

    def _get_help_string(self, action):
        text = action.help or ""
        return text if "default" in text else super()._get_help_string(action)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="homatt", description="Generalized homogeneous rigid-body attitude control (Zhou, Polyakov, Zheng).",
        formatter_class=_DefaultsFormatter,
    )
    parser.add_argument("--version", action="version", version=f"homatt {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    fmt = {"formatter_class": _DefaultsFormatter}
    _add_parser = sub.add_parser

    def add_parser(name, **kwargs):  # every SUB --help opens with its paragraph of DESCRIPTIONS
        return _add_parser(name, description=DESCRIPTIONS[name], **kwargs)

    sub.add_parser = add_parser

    p = sub.add_parser("design", help="Theorem 3 / Corollary 2 design from gains, or a vehicle's certified design "
                       "from its specs (--inertia, --torque-limit, --max-angle)", **fmt)
    p.add_argument("--mu", default=None, help="homogeneity degree in [-1, 1) (default -1/3; from specs: searched); "
                   "with --fixed-time, mu2 in [-1, 0)")
    p.add_argument("--k1", default="12", help="K1: k (k I_3), 'a,b,c' (diagonal) or 9 numbers (row-major)")
    p.add_argument("--k2", default="6", help="k2 > 0")
    p.add_argument("--epsilon", default=None, help="epsilon of P (default: the one maximising rho)")
    p.add_argument("--xi0", default=None, help="initial error, 6 numbers theta_e, omega_e (default: the paper's)")
    p.add_argument("--level", default=None, help="for mu >= 0: the level of ||xi||_d to reach (default 1e-3)")
    p.add_argument("--fixed-time", action="store_true", help="Corollary 2 design (--mu is mu2)")
    p.add_argument("--mu1", default=None, help="Corollary 2 outer degree in (0, 1) (default -mu2)")
    p.add_argument("--json", action="store_true", help="print JSON (strict: no NaN or Infinity)")
    g = p.add_argument_group("design from a vehicle's specs (certified in interval arithmetic)")
    g.add_argument("--inertia", default=None, help="3 principal moments, 9 numbers (3x3, row-major) or a 3x3 list "
                   "'[[a,b,c],[d,e,f],[g,h,i]]' [kg m^2]")
    g.add_argument("--torque-limit", default=None, help="per-axis torque limit: one number or 3 [N m]")
    g.add_argument("--max-angle", default=None, help="initial set: largest |theta_e(0)| [deg], at most 180")
    g.add_argument("--max-rate", default=None, help="(default 0) initial set: largest |omega_e(0)| [rad/s]")
    g.add_argument("--settling-time", default=None, help="settling-time target [s] (default: the fastest the limit allows)")
    g.add_argument("--reference-rate", default=None, help="(default 0) bound on |omega_d| [rad/s] (any direction)")
    g.add_argument("--reference-acceleration", default=None, help="(default 0) bound on |d omega_d/dt| [rad/s^2]")
    g.add_argument("--reference", default=None, help="'paper': use Section 5's reference itself over [0, 10] s")
    g.add_argument("--from-pd", default=None, help="KP,KD of a tuned PD u = -KP theta_e - KD omega_e: its homogeneous "
                   "version, equal on the unit level set")
    g.add_argument("--control-period", default=None, help="(default 0.001) controller period [s]")
    i = p.add_argument_group("integral action (the homogeneous PID, docs/integral.md; needs cvxpy)")
    i.add_argument("--integral", action="store_true", help="design the homogeneous PID u_hom_pi instead")
    i.add_argument("--from-pid", default=None, help="KP,KI,KD of the PID it equals on the unit sphere (default 12,8,6)")
    i.add_argument("--integral-limit", default=None, help="(default none) clamp of each integral component [rad s]")
    i.add_argument("--windup-limit", default=None, help="no integration while max |u_i| exceeds it [rad/s^2] "
                   "(default: what --torque-limit delivers on --inertia, else none)")
    r = p.add_argument_group("the loop as flown (the practical guarantee, verified by simulation: docs/real-loop.md)")
    r.add_argument("--delay", default=None, help="(default 0) 0 or 1 control period of computation delay")
    r.add_argument("--digital-law", default=None, choices=("zoh", "implicit", "semi-implicit", "auto"),
                   help="(default zoh) u_hom held over the period, homatt's implicit or semi-implicit law, or the "
                   "design search picks")
    r.add_argument("--attitude-noise", default=None, help="(default 0) bound on each component of the attitude "
                   "error n_R [rad] (a Gaussian's k sigma: see docs/real-loop.md)")
    r.add_argument("--rate-noise", default=None, help="(default 0) bound on each component of the gyro error [rad/s]")
    r.add_argument("--inertia-uncertainty", default=None, help="(default 0) D: the true J is any with "
                   "(1-D) J0 <= J <= (1+D) J0")
    r.add_argument("--disturbance-torque", default=None, help="(default 0) bound on a disturbance torque's norm [N m]")
    r.add_argument("--pointing-accuracy", default=None, help="required |theta_e| after the slew [deg]: the design "
                   "meeting it (and --rate-stability) soonest")
    r.add_argument("--rate-stability", default=None, help="required |omega_e| after the slew [rad/s]")
    g.add_argument("--objective", default="settling", choices=("settling", "slew"),
                   help="settling: the design over the initial set; slew: the rest-to-rest slew of --max-angle planned "
                   "as an eigenaxis profile and tracked by a certified design (docs/slews.md)")
    g.add_argument("--slew-axis", default=None, help="with --objective slew: the axis (3 numbers, body axes) or 'worst' "
                   "(default: the worst axis for a bang-bang slew)")
    g.add_argument("--start-rate", default=None, help="with --objective slew: (default 0) the body's rate at the start "
                   "about the slew axis [rad/s], negative when turning away from the target")
    g.add_argument("--tracking-angle", default=None, help="with --objective slew: (default 0.0573) largest attitude "
                   "error from the profile's start [deg]")
    g.add_argument("--tracking-rate", default=None, help="with --objective slew: (default 1e-4) largest rate error "
                   "at the start [rad/s]")
    g.add_argument("--compare", action="store_true", help="also simulate the design's slews against the eigenaxis "
                   "bang-bang time, a PD of the same torque budget, a saturated PD and Lee's controller")
    r.add_argument("--adversary", default=None, help=f"(default {DEFAULT_ADVERSARY_RUNS}) simulated runs of the "
                   "adversary that searches the admissible noise, disturbances, inertias and starts for the worst run "
                   "(docs/real-loop.md); the bounds cover what it finds; 0 skips it")
    r.add_argument("--check", default=None, help=f"(default {DEFAULT_CHECK_RUNS}) simulated runs behind the practical "
                   "guarantee; 0 skips it (then only the continuous-time bounds are printed)")
    g.add_argument("--torque-margin", default=None, help="(default 0.05) share of the limit kept for the sampled loop")
    g.add_argument("--save", default=None, help="write the design (JSON) for homatt certify / verify / simulate")
    p.set_defaults(func=_cmd_design)

    p = sub.add_parser("export-c", help="write the controller as a dependency-free C99 library (make test checks it)",
                       **fmt)
    p.add_argument("--out", required=True, help="output folder (created; files in it are replaced)")
    p.add_argument("--design", default=None, help="a saved design (homatt design --save): its gains, inertia, limit")
    p.add_argument("--float32", action="store_true", help="float instead of double (most microcontrollers)")
    p.add_argument("--rate-law", default=None, help="GAIN,MU[,RATE_LIMIT]: export the cascade's rate-setpoint law "
                   "(homatt_rate_setpoint, docs/multirotor.md) instead of a torque law")
    p.add_argument("--yaw-weight", default=None, help="with --rate-law: (default 1) share of the yaw error corrected "
                   "with the tilt")
    p.add_argument("--mu", default=None, help="gains: homogeneity degree (default -1/3; from specs: searched)")
    p.add_argument("--k1", default="12", help="gains: K1 (k, 'a,b,c' or 9 numbers)")
    p.add_argument("--k2", default="6", help="gains: k2")
    p.add_argument("--epsilon", default=None, help="gains: epsilon of P (default: the one maximising rho)")
    p.add_argument("--fixed-time", action="store_true", help="Corollary 2 (u_fxt)")
    p.add_argument("--mu1", default=None, help="Corollary 2 outer degree (default -mu2)")
    p.add_argument("--inertia", default=None, help="3 moments or 9 numbers [kg m^2] (default: the paper's body)")
    p.add_argument("--torque-limit", default=None, help="per-axis saturation [N m] (default: none)")
    p.add_argument("--max-angle", default=None, help="from specs (as homatt design): initial set's max |theta_e| [deg]")
    for opt in ("--max-rate", "--settling-time", "--reference-rate", "--reference-acceleration", "--reference",
                "--from-pd", "--control-period", "--torque-margin"):
        p.add_argument(opt, default=None, help=f"from specs: as homatt design {opt}")
    p.add_argument("--integral", action="store_true", help="the homogeneous PID (as homatt design --integral)")
    for opt, text in (("--from-pid", "KP,KI,KD"), ("--integral-limit", "[rad s]"), ("--windup-limit", "[rad/s^2]")):
        p.add_argument(opt, default=None, help=f"with --integral: as homatt design {opt} {text}")
    p.set_defaults(func=_cmd_export_c)

    p = sub.add_parser("certify", help="recheck a saved design in interval arithmetic; exit 1 if a condition fails",
                       **fmt)
    p.add_argument("design", help="design file written by homatt design --save")
    p.add_argument("--json", action="store_true", help="print the certificate as JSON")
    p.set_defaults(func=_cmd_certify)

    p = sub.add_parser("compile", help="compile the kernels every command needs, in parallel, into the cache", **fmt)
    p.add_argument("--jobs", type=int, default=None, help="processes (default: one per group, at most "
                   "the number of cores)")
    p.set_defaults(func=_cmd_compile)

    p = sub.add_parser("reproduce", help="reproduce the paper's Section 5 (figures, Table 1, claims)", **fmt)
    p.add_argument("--out", default="results", help="output folder (created; files in it are replaced)")
    p.add_argument("--seeds", type=int, default=8, help="Case 2 noise seeds (an integer >= 1)")
    p.add_argument("--t-final", type=float, default=10.0,
                   help="simulated time [s], >= 6 (Case 2 accuracy is measured over [6, t_final])")
    p.add_argument("--sampling", choices=["zoh", "stage"], default="zoh",
                   help="controller: zero-order hold each 1 ms, or evaluated at every RK4 stage")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("simulate", help="run one's own closed loop from a TOML scenario", **fmt)
    p.add_argument("scenario", nargs="?", default=None, help="scenario file (.toml); see --template")
    p.add_argument("--template", action="store_true", help="print a commented scenario and exit")
    p.add_argument("--design", default=None, help="a saved design (homatt design --save) flown in place of the "
                   "scenario's [controller]; its practical guarantee judges each run")
    p.add_argument("--out", default="scenario-out", help="output folder (created; files in it are replaced)")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("sampling", help="floors, chattering and energy against the control period, explicit vs "
                       "implicit digital laws (Dask)", **fmt)
    p.add_argument("--out", default=None,
                   help="output folder (default: sampling-HASH of the arguments); same arguments resume")
    p.add_argument("--overwrite", action="store_true", help="replace a study with other arguments in --out")
    p.add_argument("--quick", action="store_true", help="7 periods, shorter runs, 2 seeds: for CI and a first look")
    p.add_argument("--seeds", type=int, default=None, help="Case 2 noise seeds (default 4; 2 with --quick)")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes (default: cores)")
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler (tcp://host:port)")
    p.add_argument("--scheduler-timeout", type=float, default=10.0, help="seconds to wait for --scheduler")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=_cmd_sampling)

    p = sub.add_parser("robustness", help="steady error vs perturbation size per controller, slopes vs "
                       "homogeneity's prediction (Dask)", **fmt)
    p.add_argument("--out", default=None,
                   help="output folder (default: robustness-HASH of the arguments); a folder with the same "
                        "arguments is resumed, one with other arguments refused")
    p.add_argument("--overwrite", action="store_true", help="replace a sweep with other arguments in --out")
    p.add_argument("--quick", action="store_true",
                   help="a small sweep (13 amplitudes over 3 decades, 2 seeds, 8 s runs): for CI and a first look")
    p.add_argument("--seeds", type=int, default=None, help="seeds for the random kinds (default 8; 2 with --quick)")
    p.add_argument("--points", type=int, default=None, help="amplitudes per kind (default 25; 13 with --quick)")
    p.add_argument("--t-final", type=float, default=None, help="run length [s] (default 10; 8 with --quick)")
    p.add_argument("--window-start", type=float, default=None,
                   help="steady error measured from this time [s] (default 6; 5 with --quick)")
    p.add_argument("--degrees", default=None, help="u_hom degrees, e.g. '-1/2,-1/3,-1/5,0' (the default)")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes (default: cores)")
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler (tcp://host:port)")
    p.add_argument("--scheduler-timeout", type=float, default=10.0, help="seconds to wait for --scheduler")
    p.add_argument("--chunk-size", type=int, default=96, help="closed loops per task and Parquet file")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=_cmd_robustness)

    p = sub.add_parser("verify", help="check Theorem 3 / Corollary 2 on many initial errors (Dask)", **fmt)
    p.add_argument("--samples", type=int, default=10000, help="initial errors to simulate")
    p.add_argument("--out", default=None,
                   help="output folder (default: verify-CONTROLLER-SAMPLES-HASH of the arguments); a folder "
                        "with the same arguments is resumed, one with other arguments refused")
    p.add_argument("--overwrite", action="store_true", help="replace a run with other arguments in --out")
    p.add_argument("--controller", default="u_hom",
                   help="a registered kind with the paper's parameters -- u_hom: Theorem 3's bound; u_fxt: "
                        "Corollary 2's fixed-time bound; lee (Lee's geometric controller), u_1, u_2 and the digital "
                        "laws: no bound, convergence within 20 s is checked (for lee use --tolerance 1e-3, its floor "
                        "on the paper's trajectory is ~1e-4); or one's own, package.module:Name (a Controller, or "
                        "a class or function making one without arguments; checked like lee)")
    p.add_argument("--tolerance", type=float, default=1e-5, help="|xi| at which a sample counts as converged")
    p.add_argument("--design", default=None, help="a saved vehicle design (homatt design --save): its body, set, "
                   "settling-time and torque bounds are checked instead of the paper's")
    p.add_argument("--practical", action="store_true", help="with --design: recheck the design's practical "
                   "guarantee (the loop as flown) on --samples new runs, in chunks on Dask; exit 1 on a violation")
    p.add_argument("--adversary", default=None, help=f"with --practical: (default {DEFAULT_ADVERSARY_RUNS}) runs of "
                   "an adversary (another seed than the design's) searching for the run that breaks a bound; 0 skips it")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes (default: cores)")
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler (tcp://host:port)")
    p.add_argument("--scheduler-timeout", type=float, default=10.0, help="seconds to wait for --scheduler")
    p.add_argument("--chunk-size", type=int, default=1000, help="samples per task and Parquet file")
    p.add_argument("--seed", type=int, default=0, help="seed of the sampling (chunk c uses [seed, c])")
    p.add_argument("--omega-max", type=float, default=5.0, help="bound on |omega_e(0)| [rad/s]")
    p.add_argument("--t-final", type=float, default=None, help="simulated time [s] (default: largest bound + 1 s)")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=_cmd_verify)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(_join_negative_values(argv))
    try:
        return int(args.func(args) or 0)
    except (ValueError, TypeError, HomattError) as exc:
        print(f"homatt {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except ImportError as exc:
        print(f"homatt {args.command}: error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print(f"homatt {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (``homatt design | head``): nothing left to say; point stdout at
        # devnull so the interpreter's final flush does not raise again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
