"""The paper's Case 1 in a few lines
==================================

The three controllers of Section 5 -- the paper's homogeneous u_hom (Theorem 3), Shi's
finite-time u_1 and the linear u_2 -- tracking the paper's reference from its initial error, on
the rotation-matrix plant with a 1 ms zero-order hold, and Theorem 3's settling-time bound for
u_hom.

    python examples/plot_paper_case1.py
"""

# %%
# The design and its guarantee
# ----------------------------
# ``design_attitude`` evaluates Theorem 3's parameters (eqs. (21)-(22)) for the paper's gains;
# its settling-time bound is evaluated at the initial error.
import matplotlib.pyplot as plt

import homatt
from homatt.experiments import constants as C

design = homatt.design_attitude(C.MU, C.K1, C.K2, C.EPSILON)
xi0 = C.initial_error()
print(f"rho-tilde = {design.rho:.6f}, settling bound from xi(0): {design.settling_time_bound(xi0):.3f} s")

# %%
# The closed loops
# ----------------
# One call per controller; each result is a time response with labelled signals.
reference = homatt.paper_reference()
controllers = {"u_hom": homatt.HomogeneousController(design), "u_1": homatt.ShiFiniteTime(),
               "u_2": homatt.LinearPD()}
fig, ax = plt.subplots(figsize=(6.4, 3.6))
for name, controller in controllers.items():
    res = homatt.simulate(controller, C.INERTIA, reference, C.R0, C.OMEGA0, 6.0)
    ax.semilogy(res.time, res.xi_norm, label=name)
    print(f"{name}: |xi| = {res.xi_norm[-1]:.2e} at t = 6 s, {len(res.jumps)} jump(s) at |theta_e| = pi")
ax.axvline(design.settling_time_bound(xi0), color="k", ls=":", label="Theorem 3 bound (u_hom)")
ax.set_xlabel("t [s]")
ax.set_ylabel("|xi|")
ax.legend()
fig.tight_layout()
