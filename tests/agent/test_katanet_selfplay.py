"""Batched katanet self-play and the network's area scoring (skips when the KataGo network is missing)."""

import numpy as np
import pytest

from videoworld.data.selfplay import GenerateConfig, chunk_path, generate
from videoworld.data.store import GameStore
from videoworld.go.board import BLACK, WHITE
from videoworld.go.coords import board_from_ascii, from_gtp

SPEC = "katanet:@temperature=1.0@temperature_moves=8"

# top left: black's 5-stone group with the eye A9 and white's 5-stone group with the eye E9 share the
# liberty C9; whoever fills it puts its own group in atari (a seki). The rest is settled.
SEKI = """
. X . O . O X . .
X X X O O O X . .
O O O X X X X . .
. . O X . . . . .
. . O X . . . . .
. . O X . . . . .
. . O X . . . . .
. . O X . . . . .
. . O X . . . . .
"""

# two white stones dead in black's top-left corner, one black stone dead in white's area
DEAD = """
O O . . X O . . .
. . . . X O . . .
. . . . X O . . .
. . . . X O . . .
. . . . X O . . .
. . . . X O . . .
. . . . X O . X .
. . . . X O . . .
. . . . X O . . .
"""


@pytest.fixture(scope="module")
def scorer(katanet_model):
    from videoworld.agent.katanet import KataNetEvaluator

    return KataNetEvaluator(device="cpu", symmetries=8)


@pytest.mark.parametrize("to_play", [BLACK, WHITE])
def test_ownership_keeps_a_seki_alive(scorer, to_play):
    from videoworld.agent.katanet import dead_stones

    board = board_from_ascii(SEKI, to_play=to_play)
    assert dead_stones(board, scorer.evaluate([board])[0].ownership) == []
    # the shared liberty C9 is neutral: bordered by both colours, it counts for neither
    score = board.score([])
    assert score.black + score.white == 80


@pytest.mark.parametrize("to_play", [BLACK, WHITE])
def test_ownership_removes_dead_stones_in_a_corner_and_inside_territory(scorer, to_play):
    from videoworld.agent.katanet import dead_stones

    board = board_from_ascii(DEAD, to_play=to_play)
    dead = dead_stones(board, scorer.evaluate([board])[0].ownership)
    assert dead == sorted([from_gtp("A9", 9), from_gtp("B9", 9), from_gtp("H3", 9)])
    score = board.score(dead)
    assert (score.black, score.white) == (45, 36)  # columns A-E against F-J once the dead stones are off


def test_katanet_player_scores_with_its_ownership(katanet_model):
    from videoworld.go.players import make_player

    p = make_player("katanet")
    assert p.dead_stones(board_from_ascii(DEAD)) == sorted([from_gtp(m, 9) for m in ("A9", "B9", "H3")])


def _cfg(**kw):
    base = dict(engine=(SPEC,), games=6, max_moves=24, scorer="katanet", seed=3, chunk=3, prefix="sp")
    base.update(kw)
    return GenerateConfig(**base)


@pytest.mark.slow
def test_batched_selfplay_reproduces_shards_and_resumes(katanet_model, tmp_path):
    cfg = _cfg()
    whole = generate(cfg, tmp_path / "whole", workers=2, progress=False)
    assert whole.games_played == 6 and whole.store_games == 6
    store = GameStore(tmp_path / "whole")
    keys = {r.key() for r in store}
    assert len(keys) == 6  # distinct games
    for rec in store:
        rec.replay()  # every move legal
        assert rec.result and rec.black == rec.white == SPEC and len(rec.moves) <= 24
    # shards played separately, one worker each, give the same bytes as the unsharded run
    generate(cfg, tmp_path / "sharded", shard=(1, 2), workers=1, progress=False)
    assert not chunk_path(tmp_path / "sharded", cfg, 0).exists()
    generate(cfg, tmp_path / "sharded", shard=(0, 2), workers=1, progress=False)
    for k in range(2):
        a, b = chunk_path(tmp_path / "sharded", cfg, k), chunk_path(tmp_path / "whole", cfg, k)
        assert a.read_bytes() == b.read_bytes()
    again = generate(cfg, tmp_path / "whole", workers=2, progress=False)  # a rerun adds nothing
    assert again.games_played == 0 and again.chunks_skipped == 2 and again.store_games == 6
    other = generate(_cfg(seed=4), tmp_path / "other", workers=2, progress=False)
    assert other.store_games == 6 and not keys & {r.key() for r in GameStore(tmp_path / "other")}


def test_repeated_games_are_replayed_then_dropped(katanet_model, tmp_path):
    """Argmax self-play of one move from the empty board is one game: each chunk keeps it once, the store once.

    What this relies on: the network's first move from the empty board wins by a margin (asserted here)
    far beyond the rounding differences between CPUs, batch sizes and batch positions; longer argmax games
    are not the same game on every CPU (near-tied later moves), so only the invariants are checked there."""
    from videoworld.agent.katanet import KataNetEvaluator
    from videoworld.go.board import Board

    p = np.sort(KataNetEvaluator(device="cpu").evaluate([Board(9)])[0].policy)[::-1]
    assert p[0] - p[1] > 0.1  # the empty board's argmax is not a near-tie
    cfg = _cfg(engine=("katanet:@temperature=0",), games=4, chunk=2, max_moves=1)
    rep = generate(cfg, tmp_path / "g", workers=1, progress=False)
    assert rep.duplicates_replaced == 2 * 3  # the second game of each chunk: 3 replays, all the same
    assert rep.cross_chunk_duplicates == 1 and rep.store_games == 1


@pytest.mark.slow
def test_longer_argmax_games_keep_only_distinct_games(katanet_model, tmp_path):
    """However a CPU rounds near-tied moves: no two kept games are identical and every replay is counted."""
    cfg = _cfg(engine=("katanet:@temperature=0",), games=4, chunk=2, max_moves=8)
    rep = generate(cfg, tmp_path / "g", workers=1, progress=False)
    keys = [r.key() for r in GameStore(tmp_path / "g")]
    assert len(keys) == len(set(keys)) == rep.store_games >= 1
    assert 0 <= rep.duplicates_replaced <= 2 * 3  # at most MAX_ATTEMPTS - 1 replays of one game per chunk


def test_resignation_when_the_value_head_is_sure(katanet_model, tmp_path):
    """A threshold of 1 makes every win probability "sure": the side to move resigns from move 6 on."""
    cfg = _cfg(engine=(SPEC + "@resign=1@resign_moves=1@resign_after=6",), games=2, chunk=2)
    generate(cfg, tmp_path / "r", workers=1, progress=False)
    for rec in GameStore(tmp_path / "r"):
        assert len(rec.moves) == 6 and rec.result == "W+R"  # black is to move after 6 moves and resigns


def test_settings_are_parsed_and_checked(katanet_model, tmp_path):
    from videoworld.agent.katanet_selfplay import SelfPlaySettings

    s = SelfPlaySettings.parse("katanet:@temperature=0.5@resign=0.05@resign_moves=2@resign_after=30@compile=0")
    assert (s.temperature, s.resign, s.resign_moves, s.resign_after, s.compile) == (0.5, 0.05, 2, 30, False)
    with pytest.raises(ValueError, match="temprature"):
        SelfPlaySettings.parse("katanet:@temprature=1")
    with pytest.raises(ValueError, match="scores with the network"):
        generate(_cfg(scorer="gnugo:10", games=1, chunk=1), tmp_path / "x", workers=1, progress=False)



def test_resigned_games_are_played_on_and_the_others_kept(katanet_model, tmp_path):
    """``gobench playon``: a resigned game keeps its moves and goes on to the cap or two passes, scored by area;
    a game that ended otherwise comes back as it was; a rerun does nothing; shards split like ``generate``'s."""
    from conftest import random_records

    from videoworld.agent.playon import play_on_store
    from videoworld.data.store import write_shard

    store = tmp_path / "games"
    resigned = random_records(2, seed=5, max_moves=6)
    for r in resigned:
        r.result = "W+R"
    write_shard(store / "a", resigned)
    write_shard(store / "b", random_records(1, seed=6, max_moves=8))
    before = list(GameStore(store))
    rep = play_on_store(store, tmp_path / "on", max_moves=16, shard=(1, 2), workers=1, progress=False)
    assert rep["shards"] == 2 and rep["shards_done"] == 1 and rep["played_on"] == 0  # shard 1 is the unresigned one
    rep = play_on_store(store, tmp_path / "on", max_moves=16, workers=1, progress=False)
    assert rep["shards_done"] == 1 and rep["played_on"] == 2 and rep["store_games"] == 3
    after = list(GameStore(tmp_path / "on"))
    for a, b in zip(before[:2], after[:2]):
        assert b.name == a.name and b.moves[:6] == a.moves and 6 < len(b.moves) <= 16
        assert b.result[:2] in ("B+", "W+") and not b.result.endswith("+R") and "played on from move 6" in b.source
        b.replay()  # every move legal
        assert len(b.moves) == 16 or [p for _, p in b.moves[-2:]] == [-1, -1]
    assert after[2] == before[2]
    assert play_on_store(store, tmp_path / "on", max_moves=16, workers=1, progress=False)["shards_done"] == 0
