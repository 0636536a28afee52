"""The API reference builds from the docstrings with no public name undocumented (the docs build's
'warnings as errors'): ``python tools/api_reference.py`` exits 1 and names any such name."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_api_reference_builds_and_documents_every_public_name(tmp_path):
    out = tmp_path / "api.md"
    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "api_reference.py"), "--out", str(out)],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    text = out.read_text()
    for name in ("homatt.loop.simulate.simulate", "homatt.design.theorem3.design_attitude", "homatt.loop.tracker.AttitudeTracker",
                 "homatt.integrations.basilisk.AttitudeControl", "homatt.so3.mrp_to_matrix"):
        assert f"### `{name}" in text, name
    assert "(no docstring)" not in text
