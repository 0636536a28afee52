"""``homatt simulate SCENARIO.toml``: one's own closed loop without writing Python.

A scenario is a TOML file (:data:`TEMPLATE`, printed by ``homatt simulate --template``): the
plant's inertia, the initial attitude (rotation vector, quaternion w-x-y-z or matrix) and body
rate, the reference (a constant attitude, or ``omega_d(t)`` as a polynomial in t from an initial
attitude), the controller (any registered kind: u_hom / u_fxt designed from mu, K1, k2, epsilon; u_1;
u_2; lee; the digital laws),
measurement noise, the paper's ``delta_2`` perturbation, torque disturbances, saturation,
sampling, ``t_final`` and seeds.  :func:`load_scenario` checks every key and value and names the
offending key in its error; :func:`run_scenario` runs one closed loop per seed and writes, per
seed, the result (``.npz``, and ``.csv``, plus ``.parquet`` when pyarrow is installed), a figure
(``|xi|`` on a log scale, theta_e, omega_e, the torque with its limits) and a summary (energy, time to
1e-3 and 1e-6, jumps, max ``|M_i|``, the Theorem 3 / Corollary 2 bound) as ``summary.json``.
Conventions as everywhere in homatt: R maps body to inertial frame, omega in the body frame, SI.

The package's modules: :mod:`~homatt.scenario.template` (the commented template),
:mod:`~homatt.scenario.parse` (TOML to a checked :class:`Scenario`), :mod:`~homatt.scenario.run`
(one closed loop per seed, judged against the guarantee that applies) and
:mod:`~homatt.scenario.report` (figures, tables and the printed summary).
"""

from .parse import Scenario, ScenarioError, load_scenario, saved_design_controller
from .report import scenario_summary_lines
from .run import run_scenario
from .template import TEMPLATE

__all__ = ["TEMPLATE", "Scenario", "load_scenario", "run_scenario", "ScenarioError", "scenario_summary_lines",
           "saved_design_controller"]
