"""The commented scenario template ``homatt simulate --template`` prints: every key, its unit and
its default."""

__all__ = ["TEMPLATE"]

TEMPLATE = """\
# homatt scenario: `homatt simulate THIS.toml --out DIR`.  SI units; R maps body to inertial
# frame, omega is the body rate.  Every key is optional unless marked; defaults are shown.

t_final = 10.0            # simulated time [s] (required)
dt = 0.001                # integrator step [s] (RKMK4)
control_period = 0.001    # controller period [s], a whole multiple of dt
# delay = 1                 # one control period of computation delay (default 0)
sampling = "zoh"          # "zoh" (held each period) or "stage" (every RK stage)
seeds = [0]               # one run per seed (noise and random torque streams)
# import = ["my_parts"]     # modules to import first (controller kinds and parts they register)
torque_limit = 0.5        # per-axis saturation |M_i| <= limit [N m]; remove for none

[plant]
inertia = [0.01, 0.0082, 0.0148]     # principal moments [kg m^2], or a full 3x3 matrix

[initial]
rotation_vector = [0.0, 0.0, 0.0]    # or: quaternion = [w, x, y, z]   or: matrix = [[...], [...], [...]]
omega = [0.0, -1.0, 0.0]             # body rate [rad/s]

[reference]
type = "polynomial_rate"             # "constant" (R_d fixed, omega_d = 0) or "polynomial_rate"
rotation_vector = [-0.3141592653589793, 2.9845130209103035, 0.0]   # R_d(0) (or quaternion / matrix)
omega_coefficients = [[0.0, 3.0, 0.0], [-0.2, -0.2, 1.0]]         # omega_d(t) = c0 + c1 t + c2 t^2 ...

[controller]
# design = "sat.json"                # a saved design (homatt design --save): its gains, inertia, guarantees
# design = "specs"                   # u_hom / u_fxt gains from specs (replaces mu, K1, k2, epsilon):
# max_angle = 180.0                  #   with these: initial set |theta_e(0)| <= max_angle [deg]
# max_rate = 1.0                     #   and |omega_e(0)| <= max_rate [rad/s]; optional settling_time [s]
type = "u_hom"                       # "u_hom", "u_fxt" (Corollary 2), "u_1" (Shi et al.), "u_2" (PD), "lee",
                                     # "u_hom_implicit", "u_hom_semi_implicit", "u_fxt_implicit" (digital laws
                                     # for control_period), a kind an imported package registers,
                                     # or one's own: "package.module:Name" (the other keys its parameters)
mu = "-1/3"                          # u_hom: degree in [-1, 1); u_fxt: mu2 in [-1, 0)
K1 = 12.0                            # a number, 3 numbers (diagonal) or a 3x3 matrix
k2 = 6.0
epsilon = 0.05                       # remove to let homatt choose the one maximising rho
# mu1 = "1/3"                        # u_fxt: outer degree in (0, 1) (default -mu2)
# kp = 12.0                          # u_1 / u_2 gains (u_2: kp, kd)
# kd = 6.0
# alpha = 0.5                        # u_1: exponent in (0, 1)
# kR = 0.12                          # lee: Lee et al.'s torque gains [N m], [N m s] (default: kp J, kd J)
# kOmega = 0.06

[noise]                              # uniform measurement noise, redrawn every control period
attitude = 0.0                       # amplitude of each component of the attitude noise [rad]
rate = 0.0                           # amplitude of each component of the rate noise [rad/s]

[perturbation]                       # the paper's delta_2 = [0; G omega]
factor = 0.0                         # G = factor * 0.01 diag(2, 2, 1)
mode = "acceleration"                # "acceleration" or "torque" (docs/interpretation.md item 10)

[disturbance]
constant_torque = [0.0, 0.0, 0.0]    # body torque [N m]
random_torque = 0.0                  # norm of a body torque redrawn every control period [N m]
# torque = "package.module:f"        # one's own body torque f(t, R, omega) -> (3,) [N m], numba-jitted or not
"""
