"""homatt: generalized homogeneous rigid-body attitude control.

Implements Zhou, Polyakov, Zheng, "Generalized Homogeneous Rigid-Body Attitude Control":
SO(3) maps (:mod:`homatt.so3`), dilations and the canonical homogeneous norm
(:mod:`homatt.homogeneous`), the Theorem 3 / Corollary 2 design (:mod:`homatt.design`), the
controllers (:mod:`homatt.controllers`) and the real-time tracker (:mod:`homatt.loop.tracker`), the
plant, references, sensor, disturbances and integrators, and one compiled closed-loop engine
(:mod:`homatt.loop.engine`) behind :func:`simulate`, :func:`simulate_batch` and :func:`solve`.

Conventions: R maps body to inertial frame, omega is the body angular velocity,
``R_e = R R_d^T = Exp(theta_e)`` with ``|theta_e| <= pi``, ``omega_e = R_d (omega - omega_d)``,
``xi = [theta_e; omega_e]``; SI units, float64; arrays carry leading batch dimensions.
"""

import importlib as _importlib
import pkgutil as _pkgutil
from importlib.metadata import PackageNotFoundError, version

from . import _compat, so3
from ._jit import get_num_threads, jit, set_num_threads
from .controllers import (Controller, FixedTimeController, GeometricController, HomogeneousController,
                          ImplicitFixedTimeController,
                          ImplicitHomogeneousController, LinearPD, PythonController, SemiImplicitHomogeneousController,
                          ShiFiniteTime)
from .design.theorem3 import AttitudeDesign, FixedTimeDesign, design_attitude, design_fixed_time
from .design.set_bounds import VehicleSpecs
from .design.vehicle_design import DesignInfeasibleError, VehicleDesign, design_for_vehicle, design_from_pd
from .design.real_loop import LoopSpecs, PracticalGuarantee
from .errors import FileFormatError, HomattError, OutputError, RunLockedError, SimulationDivergedError
from .loop import parts
from .loop.disturbances import ConstantTorque, RandomTorque, RatePerturbation, TorqueDisturbance, TorqueSequence
from .loop.events import ConvergedBelow
from .homogeneous import Dilation, HomogeneousNorm, SwitchedNorm
from .loop.integrators import LIE_EULER, RKMK4, ExplicitRKMK
from .loop.plant import RigidBody
from .loop.results import BatchResult, BatchSummary, SimulationResult
from .loop.sensors import MeasurementNoise, NoiseSequence
from .loop.simulate import SaveAt, simulate, simulate_batch, solve
from .loop.tracker import AttitudeTracker, torque_law
from .loop.tracking_error import tracking_error
from .loop.trajectories import ConstantAttitude, FunctionReference, IntegratedReference, PolynomialRate
from . import loop as _loop

# every other module of the loop is a part too (a built-in disturbance, sensor or stop event is
# one file, registered when imported), after the modules above so their parts keep their order
for _info in _pkgutil.iter_modules(_loop.__path__):
    if not _info.name.startswith("_"):
        _importlib.import_module(f"{_loop.__name__}.{_info.name}")
from .experiments.constants import paper_reference
from .studies.real_loop import design_for_real_loop
from .studies.saved_designs import load_design

_compat.install()

try:
    __version__ = version("homatt")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0.3.0"

__all__ = [
    # math
    "so3",
    "Dilation",
    "HomogeneousNorm",
    "SwitchedNorm",
    # design
    "AttitudeDesign",
    "FixedTimeDesign",
    "design_attitude",
    "design_fixed_time",
    "VehicleSpecs",
    "VehicleDesign",
    "DesignInfeasibleError",
    "design_for_vehicle",
    "design_from_pd",
    "LoopSpecs",
    "PracticalGuarantee",
    "design_for_real_loop",
    "load_design",
    # controllers and tracker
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
    "AttitudeTracker",
    "torque_law",
    "tracking_error",
    # the world around the controller
    "RigidBody",
    "ConstantAttitude",
    "IntegratedReference",
    "PolynomialRate",
    "FunctionReference",
    "paper_reference",
    "parts",
    "ConvergedBelow",
    "MeasurementNoise",
    "NoiseSequence",
    "RatePerturbation",
    "ConstantTorque",
    "RandomTorque",
    "TorqueDisturbance",
    "TorqueSequence",
    # simulation
    "ExplicitRKMK",
    "RKMK4",
    "LIE_EULER",
    "SaveAt",
    "solve",
    "simulate",
    "simulate_batch",
    "SimulationResult",
    "BatchResult",
    "BatchSummary",
    # errors
    "HomattError",
    "SimulationDivergedError",
    "FileFormatError",
    "OutputError",
    "RunLockedError",
    # compiling your own laws, threads
    "jit",
    "get_num_threads",
    "set_num_threads",
]
