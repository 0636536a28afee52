"""Test-run settings.  ``HOMATT_NO_SKIP=1`` (set by ``.ci/run``) turns every skip -- a test's, or a
module's ``importorskip`` at collection -- into a failure, so a broken or missing extra cannot hide
behind a skip in CI; locally, without it, skips stay skips.

A run on several workers (``-n 2``) first fills the kernel cache with ``homatt compile``'s groups,
two processes side by side, so that the workers load the kernels instead of each compiling the
same ones (``HOMATT_NO_WARMUP=1`` skips it)."""

import os
import sys
import time

import pytest

NO_SKIP = os.environ.get("HOMATT_NO_SKIP") == "1"

# One BLAS thread per process: the two workers (and the warm-up's two compilers) already fill the
# two cores, and an idle OpenBLAS thread spins on its core -- the LMI test took 49 s with a cold
# cache under -n 2 against 8 s alone.  Set before the workers start, so they inherit it.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")


def _fail(report, what: str) -> None:
    report.outcome = "failed"
    report.longrepr = f"HOMATT_NO_SKIP=1: {what} may not be skipped in CI ({report.longrepr})"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if NO_SKIP and report.skipped and not hasattr(report, "wasxfail"):
        _fail(report, f"test {item.nodeid}")


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    report = outcome.get_result()
    if NO_SKIP and report.skipped:
        _fail(report, f"module {collector.nodeid}")


def pytest_sessionstart(session):
    config = session.config
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return  # an xdist worker, or a run without workers
    if os.environ.get("HOMATT_NO_WARMUP") == "1":
        return
    from homatt._jit import CACHE
    from homatt.warmup import compile_kernels

    if not CACHE:
        return
    start = time.perf_counter()
    try:
        times = compile_kernels()
    except Exception as exc:  # noqa: BLE001 - the warm-up only saves time; the tests themselves judge
        print(f"homatt compile: warm-up skipped ({type(exc).__name__}: {exc}); the workers compile as they go",
              file=sys.stderr, flush=True)
        return
    print(f"homatt compile: kernels cached in {time.perf_counter() - start:.1f} s ("
          + ", ".join(f"{k} {v:.1f} s" for k, v in times.items()) + ")", file=sys.stderr, flush=True)
