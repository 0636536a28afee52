"""The boundary probe (tests/boundary_probe.py): hundreds of bad or edge-case calls of the public
API and the command line, each in a worker process with a timeout.  None may return silently
(NaN, a wrong value, a bad call accepted), raise an obscure error or hang."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

import boundary_probe  # noqa: E402


@pytest.mark.slow
def test_probe_finds_no_silent_result_no_obscure_error_and_no_hang():
    report = boundary_probe.probe(timeout=120.0)
    counts = report["counts"]
    assert sum(counts.values()) >= 300
    failures = [f"{c['outcome']} {c.get('name', c['index'])}: {c['detail']}" for c in report["cases"]
                if c["outcome"] not in ("clear", "handled")]
    assert not failures, "\n".join(failures)
    assert counts.get("clear", 0) > 0 and counts.get("handled", 0) > 0
