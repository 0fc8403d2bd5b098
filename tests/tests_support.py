"""Helpers shared by test modules (importable because pytest puts ``tests/`` on the path)."""

from pathlib import Path


def random_store(folder: Path, games: int = 4, seed: int = 7, max_moves: int = 30) -> Path:
    from videoworld.data.store import write_shard
    from videoworld.go.match import play_game
    from videoworld.go.players import RandomPlayer

    recs = [play_game(RandomPlayer(seed + 2 * k), RandomPlayer(seed + 2 * k + 1), max_moves=max_moves, seed=seed + k)
            for k in range(games)]
    write_shard(Path(folder) / "random", recs)
    return Path(folder)


class SerialExecutor:
    """A stand-in for ``ProcessPoolExecutor`` running tasks inline (so a failure can be injected deterministically)."""

    def __init__(self, *a):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def submit(self, fn, *args):
        from concurrent.futures import Future

        f = Future()
        f.set_result(fn(*args))
        return f
