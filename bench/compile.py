"""What a first run compiles: the engine, a second controller, the stage-sampled mode.

    python bench/compile.py

Runs, in a fresh process with the kernel cache off (``HOMATT_NO_CACHE=1``), a 1 s simulation of
the paper's u_hom, then of u_2 (a second controller: only its per-controller part compiles), then
of u_2 with stage sampling, and prints the wall time of each first run (compilation included).
"""

from __future__ import annotations

import os
import subprocess
import sys

_CHILD = r"""
import time
import numpy as np
import homatt
from homatt import LinearPD, HomogeneousController, paper_reference, simulate
from homatt.experiments import constants as C

d = homatt.design_attitude(C.MU, C.K1, C.K2, C.EPSILON)
ref = paper_reference(horizon=2.0)
runs = (("u_hom, held (compiles the engine)", HomogeneousController(d), "zoh"),
        ("u_2, held (a second controller)", LinearPD(), "zoh"),
        ("u_2, stage sampling (the sampled mode)", LinearPD(), "stage"))
for name, ctrl, sampling in runs:
    t0 = time.perf_counter()
    simulate(ctrl, C.INERTIA, ref, C.R0, C.OMEGA0, 1.0, sampling=sampling)
    print(f"{name:45s}{time.perf_counter() - t0:8.1f} s", flush=True)
"""


def main() -> None:
    env = dict(os.environ, HOMATT_NO_CACHE="1")
    print("first runs with the kernel cache off (HOMATT_NO_CACHE=1), one process:")
    subprocess.run([sys.executable, "-c", _CHILD], check=True, env=env, stderr=subprocess.DEVNULL)


if __name__ == "__main__":
    main()
