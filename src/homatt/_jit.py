"""How homatt compiles: one ``jit`` decorator, the kernel cache, law registries, the thread pool.

Every formula of homatt is written once, as a function decorated with :func:`jit` (numba
``njit`` with ``nogil=True``) in the module of its math.  Public functions are thin wrappers.
``NUMBA_DISABLE_JIT=1`` (numba's own switch) runs the very same code as plain Python, for
debugging; nothing else changes.

Cache
-----
Compiled kernels are written to numba's on-disk cache and loaded by later processes.  numba keys
a cached kernel on its own source file only, so a kernel that calls a function defined in another
file would be loaded stale after that file changed.  homatt therefore stamps each kernel with a
hash of the sources it can be compiled from (:func:`module_stamp`): its module and the homatt
modules that module imports, transitively, plus -- per specialisation -- the modules of the
record classes in its signature and of the laws registered for them.  Editing or adding one
module recompiles only the kernels that depend on it; an unchanged installation never
recompiles.  The cache lives in the package's ``__pycache__`` (or numba's user-wide cache
directory if that is not writable, or ``NUMBA_CACHE_DIR`` if set).  ``HOMATT_NO_CACHE=1`` turns it
off.  ``homatt compile`` (:mod:`homatt.warmup`) fills it ahead, in parallel.  A process's first
compilation says so on stderr (``homatt: compiling ...``), and each that took a second or more
says how long (``HOMATT_QUIET_COMPILE=1`` silences both).

Dispatch on parameter records
-----------------------------
A controller (or a reference, or a part of the loop: :mod:`homatt.loop.parts`) is a frozen
``NamedTuple`` of arrays and floats
-- its *record* -- plus a compiled *law* registered for that record class with
:meth:`LawRegistry.register`.  A registry's generic function (e.g.
:func:`homatt.controllers.base.control_law`) is overloaded for numba: when compiled code calls it
with a record, the law registered for the record's class is compiled in, so the closed-loop engine
knows no controller or part by name and a new one needs no edit outside its own module.

Threads
-------
No kernel opens a numba parallel region.  Batches are split into chunks that a thread pool runs
through the ``nogil`` kernels (:func:`run_chunked`); a single trajectory or a single call never
leaves the calling thread.  ``HOMATT_NUM_THREADS`` (default: the number of cores) sizes the pool;
:func:`set_num_threads` changes it (e.g. to 1 inside Dask workers).
"""

from __future__ import annotations

import ast
import concurrent.futures
import hashlib
import inspect
import os
import sys
import threading
import time
import warnings
from pathlib import Path

import numba
from numba import njit, types
from numba.extending import overload

try:  # numba's cache internals (a layout this module knows; without them, numba's own cache)
    from numba.core import caching
except ImportError:  # pragma: no cover - numba without the caching module
    caching = None

__all__ = [
    "jit",
    "JIT_DISABLED",
    "LawRegistry",
    "run_chunked",
    "set_num_threads",
    "get_num_threads",
    "python_callback",
    "call_python",
]

PACKAGE_DIR = Path(__file__).resolve().parent
JIT_DISABLED = bool(numba.config.DISABLE_JIT)
CACHE = not JIT_DISABLED and os.environ.get("HOMATT_NO_CACHE", "") in ("", "0")

#: options of every homatt kernel: no GIL (the thread pool runs them concurrently), NumPy's
#: floating-point error model (inf/NaN instead of exceptions in the innermost loops), IEEE
#: arithmetic (no fastmath: the solvers rely on exact comparisons and Taylor thresholds), and no
#: reference counting (``_nrt=False``): a kernel never allocates, it works on arrays its caller
#: owns, so the atomic increments and decrements numba would wrap around every array argument
#: of every call (over half the time of a simulation step) are left out.
JIT_OPTIONS = {"cache": CACHE, "nogil": True, "error_model": "numpy", "fastmath": False, "_nrt": False}


#: parameter names of the functions compiled once per controller type (see :func:`jit`, ``hot``)
SPECIALISED_PARAMETERS = ("ctrl", "controller")


def _inline_unless_specialised(expr, caller_ir, callee_ir) -> bool:
    """numba inlining cost model of ``hot`` kernels: inline into every caller except those
    compiled once per controller type (a parameter named ``ctrl``/``controller``), where the
    copy would be compiled again for every controller."""
    return not any(name in SPECIALISED_PARAMETERS for name in caller_ir.arg_names)


def jit(function=None, *, python_objects: bool = False, internal: bool = False, hot: bool = False,
        **options):
    """``numba.njit`` with homatt's options (:data:`JIT_OPTIONS`), usable bare or with options.

    ``python_objects=True`` keeps numba's reference counting, for the few kernels that call back
    into Python (object mode) or allocate.  ``internal=True`` marks a function only compiled code
    calls: numba then builds no CPython wrapper for it, which for functions taking the engine's
    large records is most of their compile time.  ``hot=True`` marks a small kernel of the inner
    loop: numba inlines it at the call site (LLVM rarely does across numba functions, and a
    numba call passes every array as 7-11 separate words, which costs more than the work of a
    small kernel), except into functions compiled per controller type."""
    opts = dict(JIT_OPTIONS, **options)
    if hot and not JIT_DISABLED:
        opts["inline"] = _inline_unless_specialised
    if python_objects:
        opts["_nrt"] = True
    if internal and not JIT_DISABLED:
        opts["no_cpython_wrapper"] = True
        opts["no_cfunc_wrapper"] = True

    def make(f):
        try:
            dispatcher = njit(**opts)(f)
        except RuntimeError as exc:  # defined where numba keeps no cache (exec, a bare REPL)
            if "cannot cache" not in str(exc):
                raise
            dispatcher = njit(**dict(opts, cache=False))(f)
            return dispatcher
        if opts.get("cache") and _HomattCache is not None:
            dispatcher._cache = _HomattCache(dispatcher.py_func)
        return dispatcher

    return make if function is None else make(function)


# ------------------------------------------------------------------------------------ cache
def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _module_file(name: str) -> Path | None:
    base = PACKAGE_DIR.parent.joinpath(*name.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _imports_of(path: Path) -> set:
    """The homatt modules a source file imports (anywhere in it, so a superset of what its
    kernels use); ``from X import name`` counts ``X.name`` when that is a module, else ``X``."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_bytes(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                found.add(sub if _module_file(sub) is not None else target)
    return {m for m in found if m.split(".")[0] == PACKAGE_DIR.name and _module_file(m) is not None}


_STAMPS: dict = {}
_GRAPH: dict = {}


def _closure(name: str) -> list:
    """``name`` and every homatt module it imports, directly or not (sorted)."""
    seen, todo = set(), [name]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        if m not in _GRAPH:
            _GRAPH[m] = _imports_of(_module_file(m))
        todo.extend(_GRAPH[m])
    return sorted(seen)


def module_stamp(name: str) -> str:
    """Hash of the sources a kernel of module ``name`` can be compiled from: the module and its
    homatt imports, transitively (and numba's version).  A kernel's cache entry is valid while
    this is unchanged, so editing one module recompiles only the kernels that depend on it."""
    if name not in _STAMPS:
        digest = hashlib.sha256(numba.__version__.encode())
        for m in _closure(name):
            digest.update(m.encode())
            digest.update(_module_file(m).read_bytes())
        _STAMPS[name] = digest.hexdigest()
    return _STAMPS[name]


def _install_cache_locators() -> None:
    """Put locators that stamp each homatt kernel with :func:`module_stamp` of its module in
    front of numba's (numba's own stamp is the file's mtime and size alone)."""
    if caching is None:  # pragma: no cover - numba without the caching module
        return
    bases = [getattr(caching, name, None) or getattr(caching, "_" + name, None)
             for name in ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")]
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    if impl is None or any(b is None for b in bases):  # pragma: no cover - other numba layout
        return
    root = str(PACKAGE_DIR)

    def make(base):
        class Locator(base):
            def get_source_stamp(self):
                return self._homatt_stamp

            @classmethod
            def from_function(cls, py_func, py_file):
                if not os.path.abspath(py_file).startswith(root + os.sep):
                    return None
                locator = super().from_function(py_func, py_file)
                if locator is not None:
                    locator._homatt_stamp = module_stamp(_module_name(Path(os.path.abspath(py_file))))
                return locator

        Locator.__name__ = "Homatt" + base.__name__.lstrip("_")
        return Locator

    impl._locator_classes[0:0] = [make(b) for b in bases]


def _signature_modules(numba_type, out: set) -> set:
    """The homatt modules that a compile signature brings in beyond the kernel's own imports:
    those of its record classes and of the laws registered for them (compiled in through the
    registries' dispatch)."""
    if isinstance(numba_type, (tuple, list)):
        for t in numba_type:
            _signature_modules(t, out)
    elif isinstance(numba_type, types.BaseNamedTuple):
        cls = numba_type.instance_class
        out.add(getattr(cls, "__module__", ""))
        for registry in LawRegistry.instances:
            law = registry._laws.get(cls)
            if law is not None:
                out.add(getattr(getattr(law, "py_func", law), "__module__", ""))
        _signature_modules(tuple(numba_type.types), out)
    elif isinstance(numba_type, types.BaseTuple):
        _signature_modules(tuple(numba_type.types), out)
    return out


def _foreign(numba_type) -> bool:
    """True if a compile signature involves a type defined outside homatt (a user's record, a
    user's jitted function): such specialisations must not enter homatt's cache, whose index
    other processes (without the user's module) have to unpickle."""
    if isinstance(numba_type, (tuple, list)):
        return any(_foreign(t) for t in numba_type)
    if isinstance(numba_type, types.BaseNamedTuple):
        module = getattr(numba_type.instance_class, "__module__", "") or ""
        return not module.startswith("homatt") or any(_foreign(t) for t in numba_type.types)
    if isinstance(numba_type, types.BaseTuple):
        return any(_foreign(t) for t in numba_type.types)
    return isinstance(numba_type, (types.Dispatcher, types.Function))


def _make_cache_class():
    FunctionCache = getattr(caching, "FunctionCache", None)
    if FunctionCache is None:  # pragma: no cover - other numba layout: numba's own cache
        return None

    class HomattCache(FunctionCache):
        """numba's function cache, without the specialisations for users' types, tolerant of an
        index it cannot read (one written by another installation: a cache miss), and keyed also
        on the sources of the records and laws a specialisation compiles in."""

        def _index_key(self, sig, codegen):
            modules = sorted(m for m in _signature_modules(sig.args if hasattr(sig, "args") else sig, set())
                             if m.split(".")[0] == PACKAGE_DIR.name and _module_file(m) is not None)
            return super()._index_key(sig, codegen) + (tuple(module_stamp(m) for m in modules),)

        def load_overload(self, sig, target_context):
            if _foreign(sig):
                return None
            try:
                return super().load_overload(sig, target_context)
            except Exception:
                return None

        def save_overload(self, sig, data):
            if _foreign(sig):
                return
            try:
                super().save_overload(sig, data)
            except Exception:  # an unreadable index: start it afresh
                try:
                    self._cache_file.flush()
                    super().save_overload(sig, data)
                except Exception:
                    pass

    return HomattCache


_HomattCache = None
if CACHE:
    _install_cache_locators()
    _HomattCache = _make_cache_class()


class _CompileNotice(numba.core.event.Listener):
    """Says on stderr when this process first compiles homatt kernels, and after each outermost
    compilation of homatt kernels that took a second or more, how long it took (numba's compile
    events nest; the outermost one includes everything compiled for that call)."""

    said = False

    def __init__(self):
        self.depth = 0
        self.start = None  # start of the outermost compilation, if it compiles homatt kernels

    def on_start(self, event):
        self.depth += 1
        dispatcher = event.data.get("dispatcher") if isinstance(event.data, dict) else None
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
        if self.depth == 1 and module.startswith("homatt"):
            self.start = time.perf_counter()
            if not type(self).said:
                type(self).said = True
                where = "cached for later runs; 'homatt compile' does it ahead" if CACHE else "caching is off"
                print(f"homatt: compiling numba kernels ({where}) ...", file=sys.stderr, flush=True)

    def on_end(self, event):
        self.depth -= 1
        if self.depth == 0 and self.start is not None:
            took = time.perf_counter() - self.start
            self.start = None
            if took >= 1.0:
                print(f"homatt: compiled in {took:.1f} s", file=sys.stderr, flush=True)


if not JIT_DISABLED and os.environ.get("HOMATT_QUIET_COMPILE", "") in ("", "0"):
    numba.core.event.register("numba:compile", _CompileNotice())

# objmode blocks (Python callbacks) hold the GIL while they run; numba says so for every
# nogil kernel that contains one.  That is expected here.
warnings.filterwarnings("ignore", message=".*object mode won't allow parallel execution.*")


# ------------------------------------------------------------------------------ registries
class LawRegistry:
    """Compiled laws keyed by the ``NamedTuple`` class of their parameter record.

    ``registry.register(RecordClass)`` decorates the law of that record: a function with the
    registry's parameter names (e.g. ``(p, xi, u, memory)`` for control laws), compiled by
    :func:`jit` (no allocation; ``python_objects=True`` if it calls back into Python) or a plain
    ``numba.njit`` function (then compiled with reference counting, so it may allocate).
    ``registry[type(record)]`` returns it for a Python record (the ``NUMBA_DISABLE_JIT`` path).
    """

    #: every registry, for the cache keys of :class:`HomattCache`
    instances: list = []

    def __init__(self, what: str, parameters: tuple):
        LawRegistry.instances.append(self)
        self.what = what
        self.parameters = tuple(parameters)
        self._laws: dict = {}

    def register(self, record_class):
        def decorate(law):
            py = getattr(law, "py_func", law)
            names = tuple(inspect.signature(py).parameters)
            if names != self.parameters:
                raise TypeError(f"a {self.what} takes the parameters {self.parameters}, "
                                f"{py.__name__} takes {names}")
            self._laws[record_class] = law
            return law

        return decorate

    def __getitem__(self, record_class):
        try:
            return self._laws[record_class]
        except KeyError:
            raise TypeError(
                f"no compiled {self.what} is registered for {record_class.__name__}"
            ) from None

    def lookup(self, numba_type, reference_counted: bool):
        """The Python function of the law for a numba record type, if its kind of compilation
        is ``reference_counted`` (else None: then that overload does not apply)."""
        if not isinstance(numba_type, types.BaseNamedTuple):
            return None
        law = self._laws.get(numba_type.instance_class)
        if law is None:
            return None
        counted = getattr(law, "targetoptions", {}).get("_nrt", True) is not False
        return getattr(law, "py_func", law) if counted == reference_counted else None

    def overload(self, generic):
        """Make ``generic(p, ...)`` dispatch, in compiled code, to the law registered for the
        class of ``p``: the law's own function becomes the implementation (one compiled function
        per record type, no forwarding layer)."""
        names = list(inspect.signature(generic).parameters)
        if tuple(names) != self.parameters:
            raise TypeError(f"{generic.__name__} must take {self.parameters}")
        args = ", ".join(names)
        for counted in (False, True):
            scope = {"lookup": self.lookup}
            # numba checks that the typer has generic's exact signature
            exec(f"def typer({args}):\n    return lookup({names[0]}, {counted})\n", scope)
            overload(generic, jit_options=dict(JIT_OPTIONS, _nrt=counted))(scope["typer"])
        return generic


# ------------------------------------------------------------------------- Python callbacks
_CALLBACKS: list = []
_CALLBACK_LOCK = threading.Lock()


def python_callback(function) -> int:
    """Register a Python callable for :func:`call_python` from compiled code; returns its index."""
    with _CALLBACK_LOCK:
        for i, f in enumerate(_CALLBACKS):
            if f is function:
                return i
        _CALLBACKS.append(function)
        return len(_CALLBACKS) - 1


def call_python(index, *args):
    """Run callback ``index`` (called inside ``numba.objmode`` blocks of compiled laws)."""
    return _CALLBACKS[index](*args)


# ----------------------------------------------------------------------------- thread pool
_POOL = None
_POOL_THREADS = 0
_POOL_LOCK = threading.Lock()


def _default_threads() -> int:
    value = os.environ.get("HOMATT_NUM_THREADS", "")
    if value.isdigit() and int(value) > 0:
        return int(value)
    return os.cpu_count() or 1


_THREADS = [_default_threads()]


def set_num_threads(n: int) -> None:
    """Threads used for batches (1: everything on the calling thread)."""
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ValueError(f"the number of threads must be an integer >= 1, got {n!r}")
    _THREADS[0] = n


def get_num_threads() -> int:
    """Threads of homatt's batch pool (``HOMATT_NUM_THREADS``, or :func:`set_num_threads`)."""
    return _THREADS[0]


def _pool(threads: int):
    global _POOL, _POOL_THREADS
    with _POOL_LOCK:
        if _POOL is None or _POOL_THREADS != threads:
            if _POOL is not None:
                _POOL.shutdown(wait=False)
            _POOL = concurrent.futures.ThreadPoolExecutor(threads, thread_name_prefix="homatt")
            _POOL_THREADS = threads
        return _POOL


def run_chunked(run, count: int, chunk: int, threads: int | None = None, done=None) -> None:
    """Call ``run(start, stop)`` over ``[0, count)`` in chunks of ``chunk``.

    With more than one chunk and more than one thread the chunks go to the thread pool, which
    hands them out one at a time (a thread slowed by a busy neighbour simply takes fewer).
    ``done(stop - start)`` is called after each chunk, on the calling thread.
    """
    threads = get_num_threads() if threads is None else threads
    bounds = [(a, min(a + chunk, count)) for a in range(0, count, chunk)]
    if threads <= 1 or len(bounds) <= 1:
        for a, b in bounds:
            run(a, b)
            if done is not None:
                done(b - a)
        return
    pool = _pool(threads)
    futures = {pool.submit(run, a, b): b - a for a, b in bounds}
    try:
        for future in concurrent.futures.as_completed(futures):
            future.result()
            if done is not None:
                done(futures[future])
    except BaseException:
        for future in futures:
            future.cancel()
        raise
