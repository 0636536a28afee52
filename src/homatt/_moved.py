"""The module paths of homatt 0.2, before the modules moved into folders (``loop/``, ``studies/``,
``design/``): importing ``homatt.engine`` gives ``homatt.loop.engine`` with a ``FutureWarning``
naming the new path, for this release.  (``homatt.simulate`` stays the function: its module is
``homatt.loop.simulate``.)"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

_GROUPS = {
    "loop": ("parts", "plant", "integrators", "sensors", "disturbances", "events", "trajectories", "tracking_error",
             "tracker", "engine", "results"),
    "studies": ("chunked", "verify", "robustness", "robustness_report", "sampling_study", "sampling_report"),
    "design": ("set_bounds", "certificate", "linear_design", "vehicle_design"),
}

#: former module path -> where it is now
MOVED = {f"homatt.{m}": f"homatt.{group}.{m}" for group, modules in _GROUPS.items() for m in modules}


class _Alias(importlib.abc.Loader):
    def __init__(self, new: str):
        self.new = new

    def create_module(self, spec):
        if not _from_numba_cache():
            warnings.warn(f"{spec.name} is now {self.new} (homatt's modules moved into folders); the old path goes in "
                          "homatt 0.4", FutureWarning, stacklevel=2)
        return importlib.import_module(self.new)

    def exec_module(self, module):
        return None


def _from_numba_cache() -> bool:
    """True when numba reads a kernel-cache index written before the move (its pickled types name
    the former paths): a stale entry, a cache miss, nothing for the user to change."""
    frame = sys._getframe(1)
    while frame is not None:
        if frame.f_globals.get("__name__") == "numba.core.caching":
            return True
        frame = frame.f_back
    return False


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        new = MOVED.get(name)
        return None if new is None else importlib.util.spec_from_loader(name, _Alias(new))


def install() -> None:
    """Put the finder of the former paths on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.append(_Finder())
