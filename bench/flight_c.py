"""Cost of the C99 flight library's tracker step against homatt's Python tracker call.

    python bench/flight_c.py

Builds the library (-O2, double and float) and a C timing driver, times homatt_torque in C over
10^5 stored random states (no Python in the loop), reports ns per call, the worst Newton iteration
count, the object size (`size`), and the median AttitudeTracker.step_with_reference call from Python.
"""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).parent))
from _common import machine, median_call_time  # noqa: E402

import homatt  # noqa: E402
from homatt.experiments import constants as C  # noqa: E402
from homatt.integrations.c_export import WARNINGS, _source_dir, params_header  # noqa: E402

DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "homatt.h"
#include "homatt_params.h"
#define N 100000
static homatt_real Q[N][4], W[N][3], QD[N][4], WD[N][3], DWD[N][3];
int main(void) {
    homatt_state st; homatt_real M[3]; double sink = 0; int worst = 0, i, rep;
    struct timespec a, b;
    FILE *f = fopen("states.bin", "rb");
    double row[17];
    for (i = 0; i < N; ++i) {
        int j;
        if (fread(row, sizeof(double), 17, f) != 17) return 1;
        for (j = 0; j < 4; ++j) { Q[i][j] = (homatt_real)row[j]; QD[i][j] = (homatt_real)row[7 + j]; }
        for (j = 0; j < 3; ++j) { W[i][j] = (homatt_real)row[4 + j]; WD[i][j] = (homatt_real)row[11 + j];
                                  DWD[i][j] = (homatt_real)row[14 + j]; }
    }
    fclose(f);
    homatt_init(&st);
    for (i = 0; i < N; ++i) {
        homatt_torque(&HOMATT_PARAMS, &st, Q[i], W[i], QD[i], WD[i], DWD[i], M);
        if (st.last_iterations > worst) worst = st.last_iterations;
    }
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (rep = 0; rep < 5; ++rep)
        for (i = 0; i < N; ++i) { homatt_torque(&HOMATT_PARAMS, &st, Q[i], W[i], QD[i], WD[i], DWD[i], M); sink += (double)M[0]; }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%.1f %d %g\n", ((double)(b.tv_sec - a.tv_sec) * 1e9 + (double)(b.tv_nsec - a.tv_nsec)) / (5.0 * N), worst, sink);
    return 0;
}
"""


def main():
    design = homatt.design_attitude(C.MU, C.K1, C.K2, C.EPSILON)
    rng = np.random.default_rng(0)
    n = 100_000
    q = Rotation.random(n, random_state=rng).as_quat(scalar_first=True)
    qd = Rotation.random(n, random_state=rng).as_quat(scalar_first=True)
    rows = np.hstack([q, rng.normal(size=(n, 3)), qd, rng.normal(size=(n, 3)), 0.3 * rng.normal(size=(n, 3))])
    print(f"machine: {machine()}; gcc -O2")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        rows.astype(np.float64).tofile(tmp / "states.bin")
        for name in ("homatt.c", "homatt.h"):
            (tmp / name).write_text((_source_dir() / name).read_text())
        (tmp / "bench.c").write_text(DRIVER)
        for single in (False, True):
            (tmp / "homatt_params.h").write_text(params_header(design, C.INERTIA, 0.5, single))
            flag = ["-DHOMATT_REAL_FLOAT"] if single else []
            subprocess.run(["cc", *WARNINGS.split(), "-Wno-conversion", "-Wno-double-promotion", "-O2", *flag,
                            "-o", "bench", "bench.c", "homatt.c", "-lm"], cwd=tmp, check=True)
            subprocess.run(["cc", *WARNINGS.split(), "-O2", *flag, "-c", "homatt.c", "-o", "homatt.o"], cwd=tmp,
                           check=True)
            ns, worst, _ = subprocess.run(["./bench"], cwd=tmp, capture_output=True, text=True,
                                          check=True).stdout.split()
            size = subprocess.run(["size", "homatt.o"], cwd=tmp, capture_output=True, text=True).stdout.splitlines()[1]
            text = size.split()[0]
            print(f"C {'float ' if single else 'double'}: {float(ns):.0f} ns per homatt_torque call, worst Newton "
                  f"iterations {worst} over {n} random states, object text {text} bytes")
    tracker = homatt.AttitudeTracker(homatt.HomogeneousController(design), C.INERTIA, homatt.ConstantAttitude())
    R = Rotation.from_quat(q[:1000], scalar_first=True).as_matrix()
    Rd = Rotation.from_quat(qd[:1000], scalar_first=True).as_matrix()
    w, wd, dwd = rows[:1000, 4:7].copy(), rows[:1000, 11:14].copy(), rows[:1000, 14:17].copy()
    k = [0]

    def call():
        i = k[0] = (k[0] + 1) % 1000
        tracker.step_with_reference(R[i], w[i], Rd[i], wd[i], dwd[i])

    t = median_call_time(call, calls=5000)
    print(f"homatt AttitudeTracker.step_with_reference from Python: {t * 1e6:.2f} us per call (median)")


if __name__ == "__main__":
    main()
