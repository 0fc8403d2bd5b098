"""Run independent work units in worker processes with one progress bar (units write their own results)."""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait


def process_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool whose workers start fresh (``spawn``): a forked child of a process that already ran
    torch can deadlock in torch's thread pools, and the neural players and the katanet oracle run torch.
    Each worker's numeric libraries get its share of the cores (2 workers x 2 threads on 2 cores ran the
    katanet oracle 8x slower than 2 x 1)."""
    threads = max(1, (os.cpu_count() or 1) // max(workers, 1))
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"), initializer=share_cores,
                               initargs=(threads,))


def share_cores(threads: int) -> None:
    """Set in a fresh worker before torch or numpy's BLAS start their thread pools."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(threads)


def run_units(fn, units: list[tuple[tuple, int]], workers: int | None = None, desc: str = "",
              unit: str = "pos", progress: bool = True) -> list:
    """Call ``fn(*args)`` for each ``(args, items)`` of ``units`` across processes; the bar counts items.

    The first failure is raised once running units have finished (what they wrote is kept)."""
    if not units:
        return []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=sum(n for _, n in units), unit=unit, desc=desc, dynamic_ncols=True)
    results = [None] * len(units)
    try:
        with process_pool(max(1, min(workers or os.cpu_count() or 1, len(units)))) as ex:
            futs = {ex.submit(fn, *args): k for k, (args, _) in enumerate(units)}
            pending = set(futs)
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished:
                    k = futs[f]
                    results[k] = f.result()
                    if bar:
                        bar.update(units[k][1])
    finally:
        if bar:
            bar.close()
    return results
