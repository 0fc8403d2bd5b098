import pytest

from videoworld.go.engines import find_gnugo, find_pachi


def _cuda():
    try:
        import torch

        return torch.cuda.is_available()
    except ImportError:
        return False


def pytest_collection_modifyitems(config, items):
    skip_gpu = pytest.mark.skip(reason="needs CUDA")
    for item in items:
        if "gpu" in item.keywords and not _cuda():
            item.add_marker(skip_gpu)


@pytest.fixture(scope="session")
def gnugo():
    if find_gnugo() is None:
        pytest.skip("GNU Go not installed (make test installs it)")
    return find_gnugo()


@pytest.fixture(scope="session")
def katanet_model():
    from videoworld.go.katanet import find_model

    if find_model() is None:
        pytest.skip("KataGo network not installed (make test installs it)")
    return find_model()


@pytest.fixture(scope="session")
def pachi():
    if find_pachi() is None:
        pytest.skip("Pachi not installed (make test installs it)")
    return find_pachi()


def random_records(n: int, seed: int = 0, max_moves: int = 40):
    """Tiny game records from random players (no engine needed)."""
    from videoworld.go.match import play_game
    from videoworld.go.players import RandomPlayer

    recs = []
    for k in range(n):
        rec = play_game(RandomPlayer(seed * 1000 + 2 * k), RandomPlayer(seed * 1000 + 2 * k + 1),
                        max_moves=max_moves, seed=seed * 1000 + k)
        rec.name, rec.source = f"rand-{seed}-{k}", "random"
        recs.append(rec)
    return recs


@pytest.fixture
def tiny_store(tmp_path):
    from videoworld.data.store import write_shard

    d = tmp_path / "games"
    write_shard(d / "a", random_records(4, seed=1))
    write_shard(d / "b", random_records(3, seed=2))
    return d
