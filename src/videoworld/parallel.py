"""Worker process pools that share the machine's cores (for every layer: games, data, evaluation)."""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor


def process_pool(workers: int, setup=None, setup_args: tuple = ()) -> ProcessPoolExecutor:
    """A process pool whose workers start fresh (``spawn``): a forked child of a process that already ran
    torch can deadlock in torch's thread pools, and the neural players and the katanet oracle run torch.
    Each worker's numeric libraries get its share of the cores (2 workers x 2 threads on 2 cores ran the
    katanet oracle 8x slower than 2 x 1). ``setup(*setup_args)``, a module-level function, runs in each
    worker once it starts (what every job would otherwise compute again: instruction embeddings)."""
    threads = max(1, (os.cpu_count() or 1) // max(workers, 1))
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"), initializer=_start_worker,
                               initargs=(threads, setup, setup_args))


def _start_worker(threads: int, setup, setup_args: tuple) -> None:
    share_cores(threads)
    if setup is not None:
        setup(*setup_args)


def share_cores(threads: int) -> None:
    """Set in a fresh worker before torch or numpy's BLAS start their thread pools."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(threads)
