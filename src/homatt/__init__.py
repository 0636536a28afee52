"""homatt: generalized homogeneous rigid-body attitude control.

Implements Zhou, Polyakov, Zheng, "Generalized Homogeneous Rigid-Body Attitude Control":
SO(3) maps (:mod:`homatt.so3`), dilations and the canonical homogeneous norm
(:mod:`homatt.homogeneous`), the Theorem 3 / Corollary 2 design (:mod:`homatt.design`), the
controllers and the real-time tracker (:mod:`homatt.controllers`), the plant, references and
simulator (:mod:`homatt.plant`, :mod:`homatt.trajectories`, :mod:`homatt.simulate`).

Conventions: R maps body to inertial frame, omega is the body angular velocity,
``R_e = R R_d^T = Exp(theta_e)`` with ``|theta_e| <= pi``, ``omega_e = R_d (omega - omega_d)``,
``xi = [theta_e; omega_e]``; SI units, float64; arrays carry leading batch dimensions.
"""

from . import so3
from .design import AttitudeDesign, FixedTimeDesign, design_attitude, design_fixed_time
from .homogeneous import Dilation, HomogeneousNorm
from .tracking_error import tracking_error

__version__ = "0.1.0"

__all__ = [
    "so3",
    "Dilation",
    "HomogeneousNorm",
    "AttitudeDesign",
    "FixedTimeDesign",
    "design_attitude",
    "design_fixed_time",
    "tracking_error",
]
