"""A zoo of vehicles from published figures: six spacecraft and three multirotors, each with its
source, for designs, tests and benchmarks on bodies the library was not tuned on.

Spacecraft (:class:`Spacecraft`): the inertia (kg m^2, body axes, products of inertia included),
the per-axis torque limit of three orthogonal reaction wheels (N m) and each wheel's momentum
capacity (N m s), the attitude sensor's bound per component (rad; ``boresight_noise`` about the
tracker's boresight, body z), the gyro's bound (rad/s), the control period (s) and an initial set
(largest angle, deg; largest rate, rad/s).  Where a published inertia exists it is used as
published; a CubeSat's is derived from the CubeSat Design Specification's mass limit and outer
dimensions: a uniform box of 85 % of the mass plus 15 % as a point mass at a stated offset from the
geometric centre (a battery or payload off centre), taken about the centre of mass, which is what
gives the products of inertia.  Wheel figures are the manufacturers' datasheets as Basilisk's
``simIncludeRW`` transcribes them.

Multirotors (:class:`Multirotor`): RotorPy's ``quad_params`` dictionaries (mass, inertia, rotor
positions and directions, ``k_eta`` thrust and ``k_m`` yaw-moment coefficients, rotor speed
limits, motor time constant ``tau_m``, the rate loop's gain ``k_w`` of its ``cmd_ctbr``
abstraction), as RotorPy ships them for the Crazyflie and the Hummingbird and as PX4's Gazebo model
gives them for the x500.

Conventions: SI units, float64, R maps body to inertial frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Spacecraft", "Multirotor", "SPACECRAFT", "MULTIROTORS", "spacecraft", "multirotor", "box_inertia",
           "ARCSEC"]

#: one arc second in radians
ARCSEC = math.pi / (180.0 * 3600.0)


def box_inertia(mass: float, size, point_share: float = 0.15, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Inertia (kg m^2) about the centre of mass of a uniform box of ``(1 - point_share) mass`` and
    outer ``size`` (m, 3 edges along the body axes) with ``point_share mass`` as a point at
    ``offset`` (m) from the box's centre (parallel-axis theorem both ways)."""
    a, b, c = (float(s) for s in size)
    m_box, m_pt = (1.0 - point_share) * mass, point_share * mass
    J = np.diag([m_box * (b * b + c * c), m_box * (a * a + c * c), m_box * (a * a + b * b)]) / 12.0
    r = np.asarray(offset, dtype=float)
    J += m_pt * (r @ r * np.eye(3) - np.outer(r, r))
    com = m_pt * r / mass  # the centre of mass, from the box's centre
    J -= mass * (com @ com * np.eye(3) - np.outer(com, com))
    return 0.5 * (J + J.T)


@dataclass(frozen=True)
class Spacecraft:
    """A spacecraft of the zoo (module doc); ``source`` says where each figure comes from."""

    name: str
    mass: float
    inertia: np.ndarray
    wheel: str
    torque_limit: float
    momentum_capacity: float
    control_period: float
    attitude_noise: float
    boresight_noise: float
    rate_noise: float
    max_angle: float
    max_rate: float
    source: str = field(repr=False, default="")

    def __post_init__(self):
        J = np.array(self.inertia, dtype=float)
        J.setflags(write=False)  # the zoo is shared: a lookup's matrix cannot change the next one's
        object.__setattr__(self, "inertia", J)

    @property
    def inertia_text(self) -> str:
        """The inertia as ``homatt design --inertia`` takes it: 9 numbers, row-major."""
        return ",".join(repr(float(x)) for x in self.inertia.ravel())

    @property
    def condition_number(self) -> float:
        """Largest over smallest principal moment."""
        w = np.linalg.eigvalsh(self.inertia)
        return float(w[-1] / w[0])


@dataclass(frozen=True)
class Multirotor:
    """A multirotor of the zoo: RotorPy's ``quad_params`` (module doc), its ``source``."""

    name: str
    quad_params: dict = field(repr=False)
    source: str = field(repr=False, default="")

    @property
    def inertia(self) -> np.ndarray:
        """The body's inertia (kg m^2) from ``quad_params``."""
        q = self.quad_params
        return np.array([[q["Ixx"], q["Ixy"], q["Ixz"]], [q["Ixy"], q["Iyy"], q["Iyz"]], [q["Ixz"], q["Iyz"], q["Izz"]]])

    @property
    def mass(self) -> float:
        """The vehicle's mass (kg)."""
        return float(self.quad_params["mass"])

    @property
    def thrust_max(self) -> float:
        """Each rotor's largest thrust (N): ``k_eta * rotor_speed_max^2``."""
        return float(self.quad_params["k_eta"] * self.quad_params["rotor_speed_max"] ** 2)

    @property
    def thrust_to_weight(self) -> float:
        """All rotors' largest thrust over the weight (g = 9.81 m/s^2)."""
        return self.quad_params["num_rotors"] * self.thrust_max / (self.mass * 9.81)


_CDS = ("CubeSat Design Specification rev. 14.1 (Cal Poly, 2022): mass limit and outer dimensions; inertia "
        "derived here (box_inertia: 85 % uniform box, 15 % point mass at the stated offset)")
_BCT_RWP015 = ("Blue Canyon RWp015 datasheet (4 mN m, 0.015 N m s), as transcribed in Basilisk "
               "utilities/simIncludeRW.py BCT_RWP015")
_NANO_RW0 = ("NanoAvionics RW0 datasheet (3.2 mN m, 0.020 N m s), as transcribed in Basilisk "
             "utilities/simIncludeRW.py NanoAvionics_RW0")
_NST = ("star tracker bounds of the Blue Canyon NST class (6 arcsec across the boresight, 40 arcsec about it, "
        "datasheet 1-sigma, taken as the bound); MEMS gyro bound 1e-4 rad/s (representative, not a datasheet)")

SPACECRAFT = {s.name: s for s in (
    Spacecraft("cubesat-1u", 2.0, box_inertia(2.0, (0.10, 0.10, 0.1135), offset=(0.02, -0.015, 0.03)),
               "CubeSpace CubeWheel Small class (0.23 mN m, 1.77 mN m s; datasheet)", 2.3e-4, 1.77e-3,
               1.0, 20 * ARCSEC, 120 * ARCSEC, 2e-4, 120.0, 0.02,
               f"{_CDS}: 1U, 2.00 kg, 10 x 10 x 11.35 cm; wheel: CubeSpace CubeWheel Small datasheet; sensors: a 1U "
               f"star tracker (20 / 120 arcsec), MEMS gyro 2e-4 rad/s (representative); 1 Hz"),
    Spacecraft("cubesat-3u", 6.0, box_inertia(6.0, (0.10, 0.10, 0.3405), offset=(0.02, 0.01, -0.08)),
               "Blue Canyon RWp015", 4e-3, 0.015, 0.1, 6 * ARCSEC, 40 * ARCSEC, 1e-4, 120.0, 0.02,
               f"{_CDS}: 3U, 6.00 kg, 10 x 10 x 34.05 cm; wheel: {_BCT_RWP015}; sensors: {_NST}; 10 Hz"),
    Spacecraft("cubesat-6u", 12.0, box_inertia(12.0, (0.10, 0.2263, 0.3405), offset=(0.02, -0.05, 0.07)),
               "NanoAvionics RW0", 3.2e-3, 0.020, 0.1, 6 * ARCSEC, 40 * ARCSEC, 1e-4, 120.0, 0.02,
               f"{_CDS}: 6U, 12.0 kg, 10 x 22.63 x 34.05 cm; wheel: {_NANO_RW0}; sensors: {_NST}; 10 Hz"),
    Spacecraft("cubesat-12u", 24.0, box_inertia(24.0, (0.2263, 0.2263, 0.3405), offset=(-0.05, 0.04, 0.08)),
               "NanoAvionics RW0", 3.2e-3, 0.020, 0.2, 6 * ARCSEC, 40 * ARCSEC, 1e-4, 120.0, 0.01,
               f"{_CDS}: 12U, 24.0 kg, 22.63 x 22.63 x 34.05 cm; wheel: {_NANO_RW0}; sensors: {_NST}; 5 Hz"),
    Spacecraft("microsat-50kg", 50.0, box_inertia(50.0, (0.5, 0.5, 0.6), offset=(0.1, -0.08, 0.12)),
               "Rocket Lab (Sinclair) RW-1.0 class (0.1 N m, 1.0 N m s; datasheet)", 0.1, 1.0, 0.1,
               6 * ARCSEC, 40 * ARCSEC, 5e-5, 180.0, 0.02,
               "a 50 kg microsatellite, 50 x 50 x 60 cm, inertia derived here (box_inertia, 15 % point mass off "
               "centre); wheel: Rocket Lab / Sinclair RW-1.0 datasheet class; sensors: star tracker of the NST class, "
               "fibre-optic-class gyro 5e-5 rad/s (representative); 10 Hz"),
    Spacecraft("large-satellite", 1500.0, np.array([[1200.0, 100.0, -200.0], [100.0, 2200.0, 300.0],
                                                    [-200.0, 300.0, 3100.0]]),
               "Honeywell HR16-100", 0.2, 100.0, 0.1, 3 * ARCSEC, 20 * ARCSEC, 1e-5, 180.0, 0.002,
               "inertia: Wie, Weiss, Arapostathis, 'Quaternion feedback regulator for spacecraft eigenaxis "
               "rotations', J. Guidance 12(3), 1989 (the spacecraft of its eigenaxis example, with products of "
               "inertia); wheel: Honeywell HR16 datasheet (0.2 N m, 100 N m s), as transcribed in Basilisk "
               "utilities/simIncludeRW.py Honeywell_HR16; sensors: representative of a large platform; 10 Hz"),
)}


def _x500() -> dict:
    """PX4's Gazebo x500 (PX4-gazebo-models, x500_base and x500 model.sdf): mass 2.0 kg, inertia
    diag(0.02167, 0.02167, 0.04), rotors at (+-0.174, +-0.174) m, motorConstant 8.54858e-6 N/(rad/s)^2,
    momentConstant 0.016 m, maxRotVelocity 1000 rad/s, timeConstantUp 0.0125 s / Down 0.025 s (the
    slower taken).  Chosen here: ``k_w`` (RotorPy's cmd_ctbr rate gain) 20 1/s, and the attitude PD
    ``kp_att = 100``, ``kd_att = 20`` (10 rad/s, critically damped: a quarter of the motors'
    1 / tau_m)."""
    d = 0.174
    return {"mass": 2.0, "Ixx": 0.02166666666666667, "Iyy": 0.02166666666666667, "Izz": 0.04000000000000001,
            "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0, "num_rotors": 4, "rotor_radius": 0.127,
            "rotor_pos": {"r1": np.array([d, d, 0.0]), "r2": np.array([d, -d, 0.0]), "r3": np.array([-d, -d, 0.0]),
                          "r4": np.array([-d, d, 0.0])},
            "rotor_directions": np.array([1, -1, 1, -1]), "rI": np.array([0, 0, 0]),
            "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0, "k_eta": 8.54858e-06, "k_m": 8.54858e-06 * 0.016,
            "k_d": 0.0, "k_z": 0.0, "k_h": 0.0, "k_flap": 0.0, "tau_m": 0.025,
            "rotor_speed_min": 0, "rotor_speed_max": 1000, "motor_noise_std": 0.0,
            "k_w": 20, "k_v": 10, "kp_att": 100, "kd_att": 20.0}


def _rotorpy(name: str) -> dict:
    """RotorPy's own parameters (the figures as RotorPy 1.x ships them, so a zoo flight and a RotorPy
    flight fly the same vehicle)."""
    if name == "crazyflie":
        r = 0.03040559
        return {"mass": 0.03, "Ixx": 1.43e-05, "Iyy": 1.43e-05, "Izz": 2.89e-05, "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0,
                "num_rotors": 4, "rotor_pos": {"r1": np.array([r, r, 0.0]), "r2": np.array([r, -r, 0.0]),
                                               "r3": np.array([-r, -r, 0.0]), "r4": np.array([-r, r, 0.0])},
                "rotor_directions": np.array([1, -1, 1, -1]), "rI": np.array([0, 0, 0]),
                "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0, "k_eta": 2.3e-08, "k_m": 7.8e-10, "k_d": 1.02506e-06,
                "k_z": 7.553e-07, "k_h": 0.0, "k_flap": 0.0, "tau_m": 0.072, "rotor_speed_min": 0,
                "rotor_speed_max": 2500, "motor_noise_std": 0.0, "k_w": 200, "k_v": 10, "kp_att": 310, "kd_att": 57.0}
    r = 0.12020815
    return {"mass": 0.5, "Ixx": 0.00365, "Iyy": 0.00368, "Izz": 0.00703, "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0,
            "num_rotors": 4, "rotor_radius": 0.1,
            "rotor_pos": {"r1": np.array([r, r, 0.0]), "r2": np.array([r, -r, 0.0]), "r3": np.array([-r, -r, 0.0]),
                          "r4": np.array([-r, r, 0.0])},
            "rotor_directions": np.array([1, -1, 1, -1]), "rI": np.array([0, 0, 0]),
            "c_Dx": 0.005, "c_Dy": 0.005, "c_Dz": 0.01, "k_eta": 5.57e-06, "k_m": 1.36e-07, "k_d": 0.000119,
            "k_z": 0.000232, "k_h": 0.00339, "k_flap": 0.0, "tau_m": 0.005, "rotor_speed_min": 0,
            "rotor_speed_max": 1500, "motor_noise_std": 0.0, "k_w": 1, "k_v": 10, "kp_att": 544, "kd_att": 46.64}


MULTIROTORS = {m.name: m for m in (
    Multirotor("crazyflie", _rotorpy("crazyflie"), "RotorPy rotorpy/vehicles/crazyflie_params.py (Bitcraze Crazyflie 2.x)"),
    Multirotor("hummingbird", _rotorpy("hummingbird"), "RotorPy rotorpy/vehicles/hummingbird_params.py (AscTec Hummingbird)"),
    Multirotor("x500", _x500(), "PX4-gazebo-models x500_base/model.sdf and x500/model.sdf (Holybro X500 class, 2.0 kg)"),
)}


def _named(table: dict, name, what: str):
    if not isinstance(name, str) or name not in table:
        raise ValueError(f"{what} must be one of {', '.join(table)}, got {name!r}")
    return table[name]


def spacecraft(name: str) -> Spacecraft:
    """The zoo's spacecraft called ``name`` (:data:`SPACECRAFT`)."""
    return _named(SPACECRAFT, name, "spacecraft")


def multirotor(name: str) -> Multirotor:
    """The zoo's multirotor called ``name`` (:data:`MULTIROTORS`); its ``quad_params`` is a fresh copy."""
    m = _named(MULTIROTORS, name, "multirotor")
    return Multirotor(m.name, _x500() if name == "x500" else _rotorpy(name), m.source)
