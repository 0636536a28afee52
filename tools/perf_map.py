"""Profile homatt's compiled kernels with Linux ``perf``: name numba's functions for it.

    HOMATT_NO_CACHE=1 perf record -F 10000 -o perf.data python tools/perf_map.py [single|batch] [REPEATS]
    perf report -i perf.data --no-children --sort sym -g none | grep _ZN

numba's machine code lives in anonymous memory, so ``perf`` shows bare addresses.  After a warm-up
run this script writes ``/tmp/perf-<pid>.map`` (the format ``perf`` reads for JIT code: address,
size, name) with every function of every compiled library it finds, then repeats the workload:
``single`` -- the paper's 10 s Case 1 as one summary run (u_hom, one thread); ``batch`` -- the same as
one row of a 128-row batch; ``verify`` -- chunks of ``homatt verify`` (1000 initial errors each, as
a worker runs them; REPEATS counts chunks).  The kernel cache must be off (``HOMATT_NO_CACHE=1``): functions loaded
from the cache carry no LLVM module to name them from, so the warm-up compiles them (the profile's
first ~50 s are the compiler).  Functions with internal linkage (the controllers' linked entry
points) are not named; their samples fall to the preceding named function.
"""

from __future__ import annotations

import gc
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))


def write_perf_map() -> int:
    """Write ``/tmp/perf-<pid>.map`` for every compiled numba function of this process; returns the
    number of functions named."""
    import numba
    from numba.core import registry

    engine = registry.cpu_target.target_context.codegen()._engine._ee
    names: dict = {}
    seen: set = set()

    def visit(library):
        if id(library) in seen:
            return
        seen.add(id(library))
        module = getattr(library, "_final_module", None)
        for function in (module.functions if module is not None else ()):
            if not function.is_declaration:
                address = engine.get_function_address(function.name)
                if address:
                    names[address] = function.name
        for linked in getattr(library, "_linking_libraries", ()):
            visit(linked)

    for obj in gc.get_objects():
        if isinstance(obj, numba.core.dispatcher.Dispatcher):
            for result in list(obj.overloads.values()):
                visit(result.library)
    addresses = sorted(names)
    with open(f"/tmp/perf-{os.getpid()}.map", "w") as fh:
        for k, address in enumerate(addresses):
            size = min(addresses[k + 1] - address, 1 << 20) if k + 1 < len(addresses) else 4096
            fh.write(f"{address:x} {size:x} {names[address]}\n")
    return len(addresses)


def main() -> None:
    from _common import paper_design
    from homatt import HomogeneousController, SaveAt, paper_reference, set_num_threads, simulate_batch
    from homatt.experiments import constants as C

    what = sys.argv[1] if len(sys.argv) > 1 else "single"
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 300
    if what not in ("single", "batch", "verify"):
        raise SystemExit("usage: perf_map.py [single|batch|verify] [REPEATS]")
    set_num_threads(1)
    if what == "verify":
        from homatt.studies.verify import verify_chunk
        settings = {"samples": 10 ** 6, "controller": "u_hom", "chunk_size": 1000, "seed": 0, "omega_max": 5.0,
                    "t_final": None, "tolerance": 1e-5, "increase_tolerance": 1e-6, "shell_fraction": 0.1}
        verify_chunk(dict(settings, chunk_size=10), 0)
        print(f"named {write_perf_map()} functions in /tmp/perf-{os.getpid()}.map", file=sys.stderr)
        for chunk in range(repeats):
            verify_chunk(settings, chunk)
        return
    rows = 1 if what == "single" else 128
    reference = paper_reference(horizon=11.0)
    ctrl = HomogeneousController(paper_design())
    R0 = np.repeat(C.R0[None], rows, axis=0)
    w0 = np.repeat(np.asarray(C.OMEGA0, dtype=float)[None], rows, axis=0)
    simulate_batch(ctrl, C.INERTIA, reference, R0, w0, 0.1, saveat=SaveAt.summary())
    print(f"named {write_perf_map()} functions in /tmp/perf-{os.getpid()}.map", file=sys.stderr)
    for _ in range(repeats if rows == 1 else max(1, repeats // rows)):
        simulate_batch(ctrl, C.INERTIA, reference, R0, w0, 10.0, saveat=SaveAt.summary())


if __name__ == "__main__":
    main()
