"""Cost of homatt's Basilisk module against Basilisk's own mrpFeedback, and against homatt.simulate.

    pip install ".[basilisk]" && python bench/basilisk.py

The paper's Case 1 body and reference (through homatt's ReferenceGenerator, the same for every
row), 10 s of dynamics at 1 ms, control at 1 ms, external torque: the wall time of
``ExecuteSimulation`` (best of 5) with mrpFeedback, with homatt's AttitudeControl running u_hom,
u_2, u_fxt and Lee's law; then homatt.simulate of the same closed loop; then the mrpFeedback and u_hom rows again
while a CPU-bound neighbour process runs.  Prints one table.
"""

import multiprocessing
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _common import best_time, machine  # noqa: E402

from homatt import simulate  # noqa: E402
from homatt.experiments import constants as C  # noqa: E402
from homatt.experiments.paper import paper_controllers  # noqa: E402
from homatt.integrations.basilisk_runs import fly, mrp_feedback_gains  # noqa: E402
from homatt.experiments.constants import paper_reference  # noqa: E402


def _busy():  # a CPU-bound neighbour
    x = 0
    while True:
        x += 1


def _rows(controllers, ref):
    out = {}
    for name, c in controllers.items():
        fly(c, C.INERTIA, ref, C.R0, C.OMEGA0, 0.01)  # compile and warm up
        out[name] = min(fly(c, C.INERTIA, ref, C.R0, C.OMEGA0, 10.0).wall_time for _ in range(5))
    return out


def main() -> int:
    ctrls, _, _ = paper_controllers()
    ref = paper_reference()
    todo = {"mrpFeedback": mrp_feedback_gains(C.K1, C.K2, C.INERTIA), "u_hom": ctrls["u_hom"],
            "u_2": ctrls["u_2"], "u_fxt": ctrls["u_fxt"], "lee": ctrls["lee"]}
    quiet = _rows(todo, ref)
    simulate(ctrls["u_hom"], C.INERTIA, ref, C.R0, C.OMEGA0, 0.01)
    homatt_run = best_time(lambda: simulate(ctrls["u_hom"], C.INERTIA, ref, C.R0, C.OMEGA0, 10.0), 5)
    neighbour = multiprocessing.get_context("spawn").Process(target=_busy, daemon=True)
    neighbour.start()
    try:
        time.sleep(0.5)
        busy = _rows({k: todo[k] for k in ("mrpFeedback", "u_hom")}, ref)
    finally:
        neighbour.terminate()
        neighbour.join()
    base = quiet["mrpFeedback"]
    print(f"machine: {machine()}")
    print("| 10 s at 1 ms, Case 1 | wall time (s) | / mrpFeedback |")
    print("|---|---|---|")
    for name, t in quiet.items():
        label = name if name == "mrpFeedback" else f"AttitudeControl({name})"
        print(f"| Basilisk, {label} | {t:.3f} | {t / base:.2f} |")
    print(f"| homatt.simulate(u_hom) | {homatt_run:.3f} | {homatt_run / base:.2f} |")
    for name, t in busy.items():
        label = name if name == "mrpFeedback" else f"AttitudeControl({name})"
        print(f"| Basilisk, {label}, busy neighbour | {t:.3f} | {t / busy['mrpFeedback']:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
