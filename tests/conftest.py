"""Test-run settings.  ``HOMATT_NO_SKIP=1`` (set by ``.ci/run``) turns every skip -- a test's, or a
module's ``importorskip`` at collection -- into a failure, so a broken or missing extra cannot hide
behind a skip in CI; locally, without it, skips stay skips."""

import os

import pytest

NO_SKIP = os.environ.get("HOMATT_NO_SKIP") == "1"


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
