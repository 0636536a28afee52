"""Studies built on many closed loops: ``chunked`` (resumable, checksummed, locked Dask runs),
``verify`` (Theorem 3's bound over a sampled set), ``robustness`` + ``robustness_report`` and
``sampling_study`` + ``sampling_report``.  See ``docs/architecture.md``.
"""
