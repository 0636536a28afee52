"""How verify's closed loop scales over this machine's cores, whatever runs the chunks.

    python tools/verify_scaling.py [CHUNKS]

Runs ``homatt verify``'s chunks (:func:`homatt.studies.verify.verify_chunk`: 1000 initial errors of
u_hom each, run to ``|xi| < 1e-5``) four ways, one after another, and prints the closed loop's
steps per second (the samples' converged steps over the wall time of their chunks) of each:

* ``alone``: one process, one thread, CHUNKS chunks (6 by default) in turn;
* ``two processes``: two such processes started at once, each on its own chunks;
* ``Dask``: a ``LocalCluster`` of two single-threaded worker processes (what ``homatt verify``
  starts), 2 x CHUNKS chunks;
* ``two threads``: one process whose chunks of 2000 initial errors the engine spreads over two
  threads.

Each figure leaves out the first chunk of its process (the kernels' load from the cache).  Two
busy cores giving less than twice one core's figure in every layout says the loss is the
machine's, not the scheduler's.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np

from homatt import set_num_threads
from homatt.studies import verify as V


def _settings(chunk_size: int) -> dict:
    return {"controller": "u_hom", "samples": 10 ** 7, "chunk_size": chunk_size, "seed": 0, "omega_max": 5.0,
            "t_final": None, "tolerance": V.TOLERANCE, "increase_tolerance": V.INCREASE_TOLERANCE,
            "shell_fraction": V.SHELL_FRACTION}


def timed_chunk(chunk: int, chunk_size: int = 1000, threads: int = 1):
    """``(steps, seconds)`` of one chunk (``threads`` > 1: the engine's threads, not verify's one)."""
    settings = _settings(chunk_size)
    if threads > 1:
        V.set_num_threads = lambda _n: set_num_threads(threads)
    t0 = time.perf_counter()
    cols = V.verify_chunk(settings, chunk)
    seconds = time.perf_counter() - t0
    return float(np.sum(cols["converged_time"]) / 1e-3), seconds


def _rate(pairs) -> float:
    pairs = list(pairs)[1:]  # the first chunk loads the kernels
    return sum(p[0] for p in pairs) / sum(p[1] for p in pairs)


def _worker(first: int, count: int, chunk_size: int, threads: int) -> None:
    print(json.dumps([timed_chunk(c, chunk_size, threads) for c in range(first, first + count)]))


def _processes(count: int, starts, chunk_size: int = 1000, threads: int = 1) -> list:
    cmd = [sys.executable, __file__, "--worker"]
    procs = [subprocess.Popen(cmd + [str(s), str(count), str(chunk_size), str(threads)], stdout=subprocess.PIPE,
                              text=True) for s in starts]
    return [_rate(json.loads(p.communicate()[0])) for p in procs]


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        _worker(*(int(a) for a in sys.argv[2:6]))
        return
    chunks = int(sys.argv[1]) if len(sys.argv) > 1 else 6
    alone = _processes(chunks, [0])[0]
    print(f"alone (one process, one thread): {alone:.3g} steps/s")
    pair = _processes(chunks, [0, chunks])
    print(f"two processes at once: {pair[0]:.3g} + {pair[1]:.3g} = {sum(pair):.3g} steps/s "
          f"({sum(pair) / alone:.2f}x alone)")
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True) as cluster, Client(cluster) as client:
        done = client.gather(client.map(timed_chunk, range(2 * chunks)))
        workers = client.run(lambda: None)
    # each worker's first chunk loaded its kernels: leave out the two slowest of the first ones
    first = sorted(range(min(4, len(done))), key=lambda k: -done[k][1])[:len(workers)]
    rest = [d for k, d in enumerate(done) if k not in first]
    dask = 2 * sum(p[0] for p in rest) / sum(p[1] for p in rest)
    print(f"Dask, two single-threaded workers: {dask:.3g} steps/s ({dask / alone:.2f}x alone)")
    threads = _processes(max(2, chunks // 2), [0], chunk_size=2000, threads=2)[0]
    print(f"one process, two threads (2000-sample chunks): {threads:.3g} steps/s ({threads / alone:.2f}x alone)")


if __name__ == "__main__":
    main()
