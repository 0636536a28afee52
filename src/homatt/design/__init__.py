"""The design layer: gains and guarantees, from the paper's parameters or from a vehicle's specs.

``theorem3`` (Theorem 3 / Corollary 2: parameters and guarantees, pure functions; its names are
re-exported here, so ``homatt.design.design_attitude`` is the same function), ``set_bounds`` (a
vehicle's specs and a design's guarantees over its initial set), ``certificate`` (the same in
interval arithmetic, python-flint), ``linear_design`` (``hpc_design`` / ``lpc2hpc``, cvxpy) and
``vehicle_design`` (a vehicle's certified design from its specs).  See ``docs/design.md``.
"""

from .theorem3 import (AttitudeDesign, FixedTimeDesign, convergence_rate, design_attitude, design_fixed_time,
                       epsilon_bounds, gain_matrix, jacobian_bound, parse_number)

__all__ = ["AttitudeDesign", "FixedTimeDesign", "design_attitude", "design_fixed_time", "jacobian_bound", "epsilon_bounds",
           "convergence_rate", "parse_number", "gain_matrix"]
