"""The vehicle zoo (homatt.vehicles, docs/vehicles.md): every spacecraft through the design doors
with the default budgets, what each prints and what it costs.

    python bench/zoo.py [--busy]

Per spacecraft: the design for the loop as flown (its control period, star tracker and gyro
bounds, +-5 % inertia, a disturbance of 1e-3 of the limit; the 200-run check and the default
adversary), its certified settling bound and the practical guarantee's accuracy and time; the
planned 120 deg slew about (1, 2, 3) at the vehicle's period (its completion bound and its ratio
to the eigenaxis bang-bang time); and the wall time of each.  ``--busy`` runs a CPU-bound
neighbour process beside it.  Run it alone otherwise: the machine has two cores.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
import time

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import busy_neighbour  # noqa: E402

from homatt.design.real_loop import LoopSpecs
from homatt.so3 import exp
from homatt.studies.real_loop import design_for_real_loop
from homatt.studies.slew_plan import plan_slew
from homatt.vehicles import SPACECRAFT


def main():
    with busy_neighbour("--busy" in sys.argv):
        _table()


def _table():
    print("| vehicle | J cond. | limit [N m] | h [s] | settling bound [s] | practical: pointing [deg], rate [rad/s], "
          "time [s] | design wall time | 120 deg slew: completion [s] (x bang-bang) | slew wall time |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    axis = np.array([1.0, 2.0, 3.0]) / math.sqrt(14.0)
    for s in SPACECRAFT.values():
        loop = LoopSpecs(s.control_period, 0, "zoh", s.attitude_noise, s.rate_noise, 0.05, 1e-3 * s.torque_limit)
        t0 = time.perf_counter()
        vd = design_for_real_loop(s.inertia, s.torque_limit, math.radians(s.max_angle), s.max_rate, loop=loop)
        t1 = time.perf_counter()
        angle = math.radians(min(120.0, s.max_angle))
        plan = plan_slew(s.inertia, s.torque_limit, exp(-angle * axis), np.eye(3), control_period=s.control_period,
                         tracking_angle=math.radians(0.0573))
        t2 = time.perf_counter()
        g = vd.practical
        print(f"| {s.name} | {s.condition_number:.2f} | {s.torque_limit:g} | {s.control_period:g} | "
              f"{vd.guarantee.settling_time_bound:.4g} | {math.degrees(g.attitude_accuracy):.3g}, "
              f"{g.rate_accuracy:.3g}, {g.time_to_accuracy:.4g} | {t1 - t0:.1f} s | "
              f"{plan.completion_bound:.4g} ({plan.completion_bound / plan.bang_bang_time:.2f}) | {t2 - t1:.1f} s |",
              flush=True)


if __name__ == "__main__":
    main()
