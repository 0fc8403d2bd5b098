import os

import pytest

from videoworld.go import engines


@pytest.mark.engines
def test_install_is_idempotent(gnugo, pachi, katanet_model, capsys):
    before = os.stat(pachi).st_mtime_ns
    infos = {i.name: i for i in engines.install_engines()}
    assert "nothing to do" in capsys.readouterr().err
    assert os.stat(pachi).st_mtime_ns == before
    assert infos["gnugo"].version.startswith("GNU Go") and infos["pachi"].version.startswith("Pachi")
    assert infos["katanet"].path == katanet_model


def test_cache_dir_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert engines.cache_dir() == tmp_path / "videoworld" / "engines"
    assert engines.find_pachi() is None  # nothing installed in an empty cache


def test_pachi_spec_below_minimum_playouts_is_a_clear_error(pachi):
    from videoworld.go.players import make_player

    with pytest.raises(ValueError, match="at least 500"):
        make_player("pachi:100")
