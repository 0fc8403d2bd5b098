"""Run independent work units in worker processes with one progress bar (units write their own results)."""

from __future__ import annotations

import os
from concurrent.futures import FIRST_COMPLETED, wait

from ..parallel import process_pool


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
