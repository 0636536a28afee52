"""Parameters of the paper's Section 5, in one place (``docs/interpretation.md``, "Paper values")."""

from __future__ import annotations

import numpy as np

from ..so3 import exp
from ..loop.tracking_error import tracking_error
from ..loop.trajectories import IntegratedReference, PolynomialRate

#: QDrone inertia, kg m^2.
INERTIA = 1e-2 * np.diag([1.0, 0.82, 1.48])
MU = -1.0 / 3.0
K1 = 12.0
K2 = 6.0
EPSILON = 0.05
ALPHA = 0.5  # u_1 exponent: (alpha - 1)/(alpha + 1) = mu
R0 = np.eye(3)
OMEGA0 = np.array([0.0, -1.0, 0.0])
THETA_D0 = np.array([-0.1 * np.pi, 0.95 * np.pi, 0.0])

#: Printed values (Section 5 and Table 1).
PRINTED_RHO = 0.3865
PRINTED_SETTLING_TIME = 10.99
PRINTED_ENERGY = {
    "case1": {"u_hom": 0.104, "u_1": 0.134, "u_2": 0.153},
    "case2": {"u_hom": 0.146, "u_1": 0.211, "u_2": 0.190},
}


#: Desired body rate ``[-0.2 t, -0.2 t + 3, t]`` (Section 5), a polynomial in t.
omega_d = PolynomialRate([[0.0, 3.0, 0.0], [-0.2, -0.2, 1.0]])
#: Its derivative ``[-0.2, -0.2, 1]``.
domega_d = omega_d.derivative


def initial_error() -> np.ndarray:
    """``xi(0)`` of the paper's simulations: R(0) = I, omega(0) = [0, -1, 0],
    R_d(0) = Exp([-0.1 pi, 0.95 pi, 0]), omega_d(0) = [0, 3, 0]."""

    return tracking_error(R0, OMEGA0, exp(THETA_D0), omega_d(0.0))


def paper_reference(horizon: float = 30.0) -> IntegratedReference:
    """Section 5's reference: ``omega_d = [-0.2 t, -0.2 t + 3, t]``, ``R_d(0) = Exp([-0.1 pi, 0.95 pi, 0])``,
    integrated over ``[0, horizon]`` s."""
    return IntegratedReference(omega_d, None, exp(THETA_D0), horizon)
