"""HOMATT_NO_SKIP=1 turns skips into failures (test and collection skips alike)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

SOURCES = {"test_skips.py": "import pytest\n\ndef test_skipped():\n    pytest.skip('an extra is missing')\n\n"
                            "def test_ok():\n    pass\n",
           "test_module_skip.py": "import pytest\npytest.importorskip('no_such_module_here')\n"}


def _run(folder, strict: bool):
    env = dict(os.environ)
    env.pop("HOMATT_NO_SKIP", None)
    if strict:
        env["HOMATT_NO_SKIP"] = "1"
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(folder)],
                          capture_output=True, text=True, env=env, cwd=folder, timeout=120)


def test_no_skip_switch(tmp_path):
    for name, text in SOURCES.items():
        folder = tmp_path / name[:-3]
        folder.mkdir()
        shutil.copyfile(Path(__file__).with_name("conftest.py"), folder / "conftest.py")
        (folder / name).write_text(text)
        local = _run(folder, strict=False)
        assert local.returncode in (0, 5) and "skipped" in local.stdout, local.stdout  # 5: nothing ran
        strict = _run(folder, strict=True)
        assert strict.returncode != 0 and "may not be skipped in CI" in strict.stdout, strict.stdout
