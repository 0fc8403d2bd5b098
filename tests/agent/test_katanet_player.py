"""KataGo's shipped network as a player and an oracle (skips when the engines cache lacks the net)."""

import numpy as np
import pytest

from videoworld.go.board import BLACK, PASS, WHITE, Board
from videoworld.go.coords import board_from_ascii, from_gtp
from videoworld.go.katanet import find_model


@pytest.fixture(scope="module")
def evaluator():
    if find_model() is None:
        pytest.skip("KataGo network not installed (make test installs it)")
    from videoworld.agent.katanet import KataNetEvaluator

    return KataNetEvaluator(device="cpu")


def _midgame(seed=5, moves=24):
    from videoworld.agent.katanet import KataNetPlayer

    p = KataNetPlayer(device="cpu", temperature=1.0, seed=seed)
    b = Board(9)
    for _ in range(moves):
        b.play(p.genmove(b, b.to_play))
    return b


def test_symmetries_give_the_same_policy(evaluator):
    """The net is trained on all 8 symmetries, not built equivariant: the policy agrees up to a small error."""
    from videoworld.agent.katanet import _sym, _unsym
    from videoworld.go.katafeatures import features

    b = _midgame()
    sp, gl = features(b)
    pols = []
    for k in range(8):
        out = evaluator.raw(_sym(sp, k)[None], gl[None])
        logits = out["policy"][0]
        board = _unsym(logits[:81].reshape(9, 9), k).reshape(81)
        z = np.append(board, logits[81])
        pols.append(np.exp(z - z.max()) / np.exp(z - z.max()).sum())
    pols = np.stack(pols)
    tv = 0.5 * np.abs(pols - pols[0]).sum(1)
    assert tv.max() < 0.15, tv
    assert len({int(np.argmax(p)) for p in pols}) == 1


def test_padded_board_equals_native(evaluator):
    """A 9x9 board inside a 19x19 tensor (plane 0 marks the board) evaluates like the 9x9 itself."""
    from videoworld.go.katafeatures import features

    b = _midgame(seed=6)
    sp, gl = features(b)
    big = np.zeros((1, 22, 19, 19), np.float32)
    big[0, :, :9, :9] = sp
    a, c = evaluator.raw(sp[None], gl[None]), evaluator.raw(big, gl[None])
    pa = a["policy"][0]
    pc = np.append(c["policy"][0][:361].reshape(19, 19)[:9, :9].reshape(81), c["policy"][0][361])
    np.testing.assert_allclose(pa, pc, rtol=1e-3, atol=2e-3)
    np.testing.assert_allclose(a["value"], c["value"], rtol=1e-3, atol=2e-3)


LADDER = """
. . . . . . . . .
. . . . . . O . .
. . . . . . O . .
. . . . . O . . .
. . . . . . . . .
. . X X . . . . .
. X O . . . . . .
. . X {breaker} . . . . .
. . . . . . . . .
"""

SEMEAI = """
. . . . . . . . .
. . . . . X X . .
. . . . . O O X .
. . . . . X X . .
. . . . . . . . .
. . O O . . . . .
. O X X . . . . .
. . O O . . . . .
. . . . . . . . .
"""


def test_reads_ladders(evaluator):
    """White's C3 is in atari; extending to D3 runs into a working ladder unless a white stone breaks it."""
    from videoworld.go.katafeatures import ladder_captured

    works = board_from_ascii(LADDER.format(breaker="."), to_play=WHITE)
    broken = board_from_ascii(LADDER.format(breaker="O"), to_play=WHITE)
    c3, d3 = from_gtp("C3", 9), from_gtp("D3", 9)
    assert ladder_captured(works, c3) and not ladder_captured(broken, c3)
    p_works = evaluator.evaluate([works])[0].policy
    p_broken = evaluator.evaluate([broken])[0].policy
    assert p_works[d3] < 0.05  # running only loses more stones
    assert int(np.argmax(p_broken)) == d3  # with the breaker, escaping is the move


def test_answers_an_atari(evaluator):
    """Both sides have a two-stone group in atari; Black to move saves its own (E3) or captures (E7)."""
    b = board_from_ascii(SEMEAI, to_play=BLACK)
    top = int(np.argmax(evaluator.evaluate([b])[0].policy))
    assert top in (from_gtp("E3", 9), from_gtp("E7", 9))


def test_player_and_oracle(evaluator):
    from videoworld.go.oracle import describe_oracle, make_oracle
    from videoworld.go.players import make_player

    b = _midgame(seed=7, moves=10)
    p = make_player("katanet", seed=1)
    m = p.genmove(b, b.to_play)
    assert m == PASS or b.is_legal(m)
    o = make_oracle("katanet")
    an = o.analyze(b, b.to_play)
    assert set(an.values) == set(b.legal_moves()) | {PASS}  # every legal move and the pass
    top = max(an.values.values())
    assert an.values[an.best] >= top - 1e-3  # the best-valued move (near-ties broken by the policy)
    assert make_oracle("katanet:@values=0").analyze(b, b.to_play).best == m  # no values: the policy's argmax
    assert all(0.0 <= v <= 1.0 for v in an.values.values())
    assert abs(sum(an.policy.values()) - 1.0) < 1e-4
    assert describe_oracle("katanet")["search"] == "none"
    assert describe_oracle("katanet:@values=0")["best"] == "policy argmax"
    sampled = make_player("katanet:@temperature=1.0", seed=3)
    assert sampled.genmove(b, b.to_play) in set(b.legal_moves()) | {PASS}
    with pytest.raises(ValueError, match="unknown katanet option"):
        make_player("katanet:@warp=9")


def test_eight_symmetry_average_plays_legal_moves(evaluator):
    from videoworld.agent.katanet import KataNetEvaluator

    ev8 = KataNetEvaluator(device="cpu", symmetries=8)
    b = _midgame(seed=8, moves=6)
    out8 = ev8.evaluate([b])[0]
    out1 = evaluator.evaluate([b])[0]
    assert out8.policy[~np.append(b.legal_mask(), True)].sum() == 0
    assert 0.5 * np.abs(out8.policy - out1.policy).sum() < 0.2
    assert ev8.evaluations == 8 and WHITE == 3 - BLACK


@pytest.mark.slow
def test_testset_and_annotate_accept_katanet(evaluator, tmp_path):
    from tests_support import random_store

    from videoworld.data.annotate import annotate_store
    from videoworld.data.store import GameStore
    from videoworld.data.testset import TestsetConfig, build_testset

    random_store(tmp_path / "games", games=1, max_moves=14)
    # annotate needs the best move only: the policy's argmax (@values=0, what `gobench annotate` recommends)
    meta = annotate_store(tmp_path / "games", tmp_path / "lab", "katanet:@values=0", workers=1, chunk=8, progress=False)
    assert meta["oracle_settings"]["engine"] == "katanet"
    store = GameStore(tmp_path / "lab")
    rec = store[0]
    b = rec.initial_board()
    for t, (colour, point) in enumerate(rec.moves):
        best = int(store.oracle_moves(0)[t])
        assert best == PASS or b.is_legal(best, colour)
        b.play(point, colour)
    ts = build_testset(tmp_path / "games", tmp_path / "ts", TestsetConfig(oracle="katanet", skip_opening=2, positions=3),
                       workers=1, progress=False)
    assert ts["oracle_settings"]["search"] == "none" and ts["positions"] == 3


def test_other_board_sizes(evaluator):
    """The same net plays 13x13 and 19x19 (evaluated at the board's own size)."""
    from videoworld.agent.katanet import KataNetPlayer

    p = KataNetPlayer(device="cpu")
    for size in (13, 19):
        b = Board(size)
        for _ in range(4):
            m = p.genmove(b, b.to_play)
            assert m != PASS and b.is_legal(m)
            b.play(m)
        assert p.last.policy.shape == (size * size + 1,)
