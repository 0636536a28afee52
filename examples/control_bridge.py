"""homatt in python-control
========================

homatt in python-control: the paper's Case 1 closed loop through ``control.input_output_response``
and the linearized error dynamics against LinearPD's closed loop.

    pip install ".[control]" && python examples/control_bridge.py
"""

import control
import numpy as np

import homatt
from homatt.experiments import constants as C
from homatt.integrations.control import initial_state, linearized_error_system, tracking_system

# u_hom of Section 5 tracking the paper's reference, as a NonlinearIOSystem
controller = homatt.HomogeneousController(homatt.design_attitude(C.MU, C.K1, C.K2))
reference = homatt.paper_reference()
system = tracking_system(homatt.AttitudeTracker(controller, C.INERTIA, reference))
t = np.arange(0.0, 1.5 + 1e-9, 1e-3)
response = control.input_output_response(system, t, 0.0, initial_state(C.R0, C.OMEGA0), solve_ivp_method="DOP853",
                                         solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12))
xi_norm = np.linalg.norm(response.outputs[:6], axis=0)

# the same loop in homatt's simulator, the controller evaluated at every stage
for dt in (1e-3, 1e-4):
    res = homatt.simulate(controller, C.INERTIA, reference, C.R0, C.OMEGA0, 1.5, dt=dt, sampling="stage")
    ours = res.xi_norm[::int(round(1e-3 / dt))]
    jump = int(res.jumps[0].time / 1e-3)
    print(f"dt = {dt:g} s: max | |xi|_control - |xi|_homatt | before the jump {np.abs(xi_norm - ours)[:jump].max():.1e}, "
          f"relative over [0, 1.5] s {(np.abs(xi_norm - ours) / ours).max():.1e}")

# mu = 0: u_hom is the linear PD, and its linearized error system has LinearPD's poles
linear_hom = linearized_error_system(homatt.HomogeneousController(homatt.design_attitude(0.0, C.K1, C.K2)), C.INERTIA)
linear_pd = linearized_error_system(homatt.LinearPD(C.K1, C.K2), C.INERTIA)
print("poles, u_hom with mu = 0:", np.round(np.sort_complex(linear_hom.poles()), 6))
print("poles, LinearPD(12, 6):  ", np.round(np.sort_complex(linear_pd.poles()), 6))
