"""Virtual controls u(xi) = d omega_e/dt for the error system (paper eq. (19)).

Every controller maps ``xi = [theta_e; omega_e]`` of shape ``(..., 6)`` to ``u`` of shape
``(..., 3)``, vectorised over the leading dimensions; ``controller(xi)`` validates its input,
``controller.evaluate(xi)`` does not.  Each is one module: a parameter record and its compiled law
(:mod:`homatt.controllers.base` says how to add one).

* :class:`HomogeneousController` -- ``u_hom`` of Theorem 3, eq. (20);
* :class:`FixedTimeController` -- ``u_fxt`` of Corollary 2, eq. (30);
* :class:`ShiFiniteTime` -- ``u_1`` of Shi et al. (Section 5), interpretation items 1-2;
* :class:`LinearPD` -- ``u_2`` (Section 5), the mu = 0 member of the homogeneous family;
* :class:`SemiImplicitHomogeneousController` -- the semi-implicit digital u_hom (the scale implicit);
* :class:`ImplicitHomogeneousController`, :class:`ImplicitFixedTimeController` -- the implicit
  (consistent) digital u_hom and u_fxt for a given control period (``docs/discretization.md``);
* :class:`GeometricController` -- Lee, Leok and McClamroch's geometric controller (a torque law);
* :class:`PythonController` -- any Python function of xi (object mode; for prototypes).

The commands name them through :data:`CONTROLLER_KINDS` (:mod:`homatt.controllers.kinds`).
"""

import importlib as _importlib
import pkgutil as _pkgutil

from ..design.theorem3 import gain_matrix
from .base import CONTROL_LAWS, MEMORY, Controller, control_law
from .kinds import CONTROLLER_KINDS, ControllerKind, Parameter, build_controller, register_controller_kind
# in this order, the order the commands list the built-in kinds in
from .homogeneous import HomogeneousController
from .fixed_time import FixedTimeController
from .shi import ShiFiniteTime
from .linear import LinearPD
from .geometric import GeometricController
from .implicit import ImplicitFixedTimeController, ImplicitHomogeneousController, SemiImplicitHomogeneousController
from .python import PythonController

# every other module of this package is a controller too: a new built-in is one file, found here
for _info in _pkgutil.iter_modules(__path__):
    if not _info.name.startswith("_"):
        _importlib.import_module(f"{__name__}.{_info.name}")

__all__ = [
    "Controller",
    "HomogeneousController",
    "FixedTimeController",
    "ImplicitHomogeneousController",
    "ImplicitFixedTimeController",
    "SemiImplicitHomogeneousController",
    "ShiFiniteTime",
    "LinearPD",
    "GeometricController",
    "PythonController",
    "CONTROL_LAWS",
    "control_law",
    "MEMORY",
    "gain_matrix",
    "CONTROLLER_KINDS",
    "ControllerKind",
    "Parameter",
    "build_controller",
    "register_controller_kind",
]
