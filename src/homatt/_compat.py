"""Everything homatt keeps for code written against an earlier release, in one place; each entry
says the release that removes it (``CHANGELOG.md`` lists them).

* **Module paths of 0.2** (before the modules moved into ``loop/``, ``studies/``, ``design/``):
  importing ``homatt.engine`` gives ``homatt.loop.engine`` with a ``FutureWarning`` naming the new
  path.  Removed in 0.4.
* **``homatt.simulate`` as a module** (``from homatt.simulate import simulate_batch``): the
  package attribute ``homatt.simulate`` is the function, so the module path is served by a proxy
  in ``sys.modules`` that forwards to ``homatt.loop.simulate`` with a ``FutureWarning``.
  Removed in 0.4.
* **``paper_reference`` in ``homatt.trajectories``** (0.2): now
  ``homatt.experiments.constants.paper_reference`` (and ``homatt.paper_reference``); reading it
  through the former module path warns.  Removed in 0.4.
* ``homatt.design.vehicle_design.check_by_simulation`` (0.2): now
  ``homatt.studies.design_check.check_by_simulation`` (it runs the loop; the design layer does
  not).  Served by :func:`moved_names` with a ``FutureWarning``.  Removed in 0.4.
* The keyword names ``noise``, ``perturbation``, ``disturbance``, ``norm``, ``record_every``,
  ``store`` of ``simulate`` / ``simulate_batch`` (now ``sensor``, ``disturbances``, ``monitor``,
  ``saveat``) are mapped by :data:`homatt.loop.simulate.FORMER_NAMES`.  Removed in 0.4.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import types
import warnings

#: the release that removes every alias of this module
REMOVED_IN = "0.4"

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
                          f"homatt {REMOVED_IN}", FutureWarning, stacklevel=2)
        module = importlib.import_module(self.new)
        if spec.name in _FORMER_ATTRIBUTES:
            return _WithFormerNames(spec.name, module)
        return module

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


#: names a 0.2 module path had that now live elsewhere: former module -> {name: (module, new path)}
_FORMER_ATTRIBUTES = {
    "homatt.trajectories": {"paper_reference": ("homatt.experiments.constants",
                                                "homatt.experiments.constants.paper_reference")},
}


class _WithFormerNames(types.ModuleType):
    """A former module path: the moved module's names, plus the names that moved elsewhere (each
    with a FutureWarning naming its new place)."""

    def __init__(self, name: str, module: types.ModuleType, former: dict | None = None):
        super().__init__(name, module.__doc__)
        self.__dict__["_module"] = module
        self.__dict__["_former"] = _FORMER_ATTRIBUTES.get(name, {}) if former is None else former

    def __getattr__(self, attr):
        if attr in self._former:
            where, new = self._former[attr]
            warnings.warn(f"{self.__name__}.{attr} is now {new}; the old path goes in homatt {REMOVED_IN}",
                          FutureWarning, stacklevel=2)
            return getattr(importlib.import_module(where), attr)
        return getattr(self._module, attr)

    def __dir__(self):
        return sorted(set(dir(self._module)) | set(self._former))


def moved_names(module_name: str, names: dict):
    """A module ``__getattr__`` (PEP 562) for names that left ``module_name``: ``names[attr]`` is
    the module that holds ``attr`` now; reading it warns and returns it from there."""

    def __getattr__(attr):
        if attr in names:
            warnings.warn(f"{module_name}.{attr} is now {names[attr]}.{attr}; the old path goes in homatt "
                          f"{REMOVED_IN}", FutureWarning, stacklevel=2)
            return getattr(importlib.import_module(names[attr]), attr)
        raise AttributeError(f"module {module_name!r} has no attribute {attr!r}")

    return __getattr__


def renamed_names(module_name: str, names: dict):
    """A module ``__getattr__`` (PEP 562) for names ``module_name`` now spells differently:
    ``names[old]`` is the new name; reading the old one warns and returns the new one."""

    def __getattr__(attr):
        if attr in names:
            warnings.warn(f"{module_name}.{attr} is now {module_name}.{names[attr]}; the old name goes in homatt "
                          f"{REMOVED_IN}", FutureWarning, stacklevel=2)
            return getattr(importlib.import_module(module_name), names[attr])
        raise AttributeError(f"module {module_name!r} has no attribute {attr!r}")

    return __getattr__


def renamed_call(old: str, new: str, function, *first):
    """A stand-in for a function of 0.3.0 now reached as ``function(*first, ...)``: calling it warns
    (naming ``new``) and forwards."""

    def former(*args, **kwargs):
        warnings.warn(f"{old} is now {new}; the old name goes in homatt {REMOVED_IN}", FutureWarning, stacklevel=2)
        return function(*first, *args, **kwargs)

    former.__name__ = old.rpartition(".")[2]
    former.__doc__ = f"Former name of {new} (a FutureWarning; removed in homatt {REMOVED_IN})."
    return former


class _SimulateModule(types.ModuleType):
    """``homatt.simulate`` used as a module path: forwards to ``homatt.loop.simulate``, warning once."""

    def __getattr__(self, attr):
        if attr.startswith("__"):
            raise AttributeError(attr)
        warnings.warn(f"the module path homatt.simulate is now homatt.loop.simulate (homatt.simulate is the "
                      f"function); the old path goes in homatt {REMOVED_IN}", FutureWarning, stacklevel=2)
        return getattr(importlib.import_module("homatt.loop.simulate"), attr)


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        new = MOVED.get(name)
        return None if new is None else importlib.util.spec_from_loader(name, _Alias(new))


def install() -> None:
    """Put the finder of the former paths on ``sys.meta_path`` (once), and the ``homatt.simulate``
    module path in ``sys.modules`` (an import then finds it there and leaves the package's
    ``homatt.simulate`` function in place)."""
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.append(_Finder())
    sys.modules.setdefault("homatt.simulate", _SimulateModule("homatt.simulate"))
