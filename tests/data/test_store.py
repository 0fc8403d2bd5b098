import io
import json
import tarfile
import zipfile

import pytest
from conftest import random_records

from videoworld.cli import main
from videoworld.data.store import GameStore, write_shard
from videoworld.go.records import RecordError
from videoworld.go.sgf import write_sgf


def test_shard_round_trip(tmp_path):
    recs = random_records(5)
    recs[0].setup_black, recs[0].komi = [], 6.5
    write_shard(tmp_path / "x", recs)
    store = GameStore(tmp_path)
    assert len(store) == 5
    for a, b in zip(recs, store):
        assert a.moves == b.moves and a.komi == b.komi and a.name == b.name and a.result == b.result
    assert store.num_moves(2) == len(recs[2].moves)
    assert not list(tmp_path.glob(".*tmp"))  # no temporary left behind


def test_store_indexes_all_shards_in_order(tiny_store):
    store = GameStore(tiny_store)
    assert len(store) == 7
    assert store[0].name == "rand-1-0" and store[4].name == "rand-2-0" and store[-1].name == "rand-2-2"
    with pytest.raises(IndexError):
        store[7]


def test_truncated_shard_is_a_clear_error(tmp_path):
    p = write_shard(tmp_path / "x", random_records(2))
    p.write_bytes(p.read_bytes()[:100])
    with pytest.raises(RecordError, match="x.games.npz"):
        GameStore(tmp_path)


def test_import_files_folders_archives_and_reports_bad_records(tmp_path, capsys):
    recs = random_records(3, seed=5)
    src = tmp_path / "src"
    src.mkdir()
    for r in recs:
        (src / f"{r.name}.sgf").write_bytes(write_sgf(r))
    (src / "dup.sgf").write_bytes(write_sgf(recs[0]))
    (src / "broken.sgf").write_bytes(b"(;SZ[9];B[ee")
    (src / "illegal.sgf").write_bytes(b"(;SZ[9];B[ee];W[ee])")
    (src / "big.sgf").write_bytes(b"(;SZ[13];B[ee])")
    tar = tmp_path / "more.tar"
    with tarfile.open(tar, "w") as t:
        data = write_sgf(random_records(1, seed=9)[0])
        info = tarfile.TarInfo("inner/g.sgf")
        info.size = len(data)
        t.addfile(info, io.BytesIO(data))
    zp = tmp_path / "more.zip"
    with zipfile.ZipFile(zp, "w") as z:
        z.writestr("z.sgf", write_sgf(random_records(1, seed=11)[0]))
        z.writestr("j.json", json.dumps({"battles": [{"idx": 0, "moves": [[[4, 4], "b"], [[3, 3], "w"]]}]}))
    rc = main(["gobench", "import", str(src), str(tar), str(zp), "--out", str(tmp_path / "out"), "--json",
               "--workers", "2"])
    assert rc == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["imported"] == 6  # 3 + tar 1 + zip sgf 1 + zip json 1 (the duplicate dropped)
    reasons = {s["file"].split("/")[-1]: s["reason"] for s in rep["skipped"]}
    assert set(reasons) == {"broken.sgf", "illegal.sgf", "big.sgf"}
    assert "occupied" in reasons["illegal.sgf"] and "size 13" in reasons["big.sgf"]
    store = GameStore(tmp_path / "out")
    assert len(store) == 6
    # SO[] from the files is kept; records without one are tagged with their corpus (folder/archive name)
    assert sorted(g.source for g in store) == ["random"] * 5 + ["sgf:more"]
