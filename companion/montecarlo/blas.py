"""One BLAS thread per worker process.

numpy's and scipy's OpenBLAS start one thread per core in every process: with one campaign
worker per core, the workers' BLAS threads then fight for the cores (on 2 cores, 400
planner-only runs took 42 s instead of 27 s). Each worker therefore sets every OpenBLAS
loaded in it to one thread, through the library's own ``*openblas_set_num_threads*``
entry point, found by name in the process's memory map (Linux); elsewhere nothing is done.
"""

from __future__ import annotations

import ctypes
import logging
from pathlib import Path

log = logging.getLogger(__name__)

MAPS = Path("/proc/self/maps")
SYMBOLS = ("openblas_set_num_threads", "openblas_set_num_threads64_",
           "scipy_openblas_set_num_threads", "scipy_openblas_set_num_threads64_")


def loaded_openblas() -> list[str]:
    """Paths of the OpenBLAS libraries mapped into this process."""
    try:
        text = MAPS.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return []
    paths = {line.split()[-1] for line in text.splitlines()
             if "openblas" in line.lower() and line.split()[-1].startswith("/")}
    return sorted(paths)


def limit_blas_threads(n: int = 1) -> int:
    """Set every loaded OpenBLAS to ``n`` threads; the number of libraries set."""
    import companion.planner  # noqa: F401, PLC0415 (load numpy's and scipy's BLAS first)

    done = 0
    for path in loaded_openblas():
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in SYMBOLS:
            fn = getattr(lib, name, None)
            if fn is not None:
                fn(ctypes.c_int(n))
                done += 1
                break
    log.debug("BLAS threads set to %d in %d libraries", n, done)
    return done
