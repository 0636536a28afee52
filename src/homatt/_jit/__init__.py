"""How homatt compiles: one ``jit`` decorator, the kernel cache, law registries, the thread pool.

One module per concern: :mod:`.options` (the compile options and switches), :mod:`.decorator`
(:func:`jit`), :mod:`.cache` (the stamped kernel cache and the compile notice), :mod:`.registry`
(:class:`LawRegistry`), :mod:`.callbacks` (Python callbacks from compiled code) and
:mod:`.threads` (the thread pool).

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

from .callbacks import call_python, python_callback
from .decorator import jit
from .options import CACHE, JIT_DISABLED, JIT_OPTIONS, SPECIALISED_PARAMETERS
from .registry import LawRegistry, overload_type_test
from .threads import get_num_threads, run_chunked, set_num_threads
from .cache import _closure, _signature_modules, module_stamp  # noqa: F401 - the cache's stamps, for tests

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
