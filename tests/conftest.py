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
def pachi():
    if find_pachi() is None:
        pytest.skip("Pachi not installed (make test installs it)")
    return find_pachi()
