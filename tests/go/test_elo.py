import math
import random

import numpy as np
import pytest

from videoworld.go.elo import elo_scale, fit_ratings, win_matrix


def _games(strength: dict, n_per_pair: int, seed: int = 0, adv: float = 0.0):
    rng = random.Random(seed)
    names = sorted(strength)
    out = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            for k in range(n_per_pair):
                bl, wh = (a, b) if k % 2 == 0 else (b, a)
                p_black = 1 / (1 + 10 ** ((strength[wh] - strength[bl] - adv) / 400))
                out.append((bl, wh, "B" if rng.random() < p_black else "W"))
    return out


def test_matches_choix_bradley_terry_on_draw_free_data():
    choix = pytest.importorskip("choix")
    strength = {"a": 0, "b": 150, "c": 300, "d": 500}
    games = _games(strength, 60, seed=1)
    r = fit_ratings(games, prior=0.0, adv=0.0, draw_elo=0.0)
    names = sorted(strength)
    idx = {n: i for i, n in enumerate(names)}
    data = [(idx[b], idx[w]) if win == "B" else (idx[w], idx[b]) for b, w, win in games]  # (winner, loser)
    theta = choix.opt_pairwise(len(names), data, alpha=0.0)
    ref = {n: theta[idx[n]] * 400 / math.log(10) for n in names}
    for n in names:
        assert r.elo[n] - r.elo["a"] == pytest.approx(ref[n] - ref["a"], abs=0.5)


def test_recovers_order_and_anchor_with_estimated_advantage_and_prior():
    strength = {"random": 0, "weak": 400, "mid": 700, "strong": 1000}
    games = _games(strength, 40, seed=2, adv=60)
    r = fit_ratings(games, anchor=("strong", 2700))
    assert r.elo["strong"] == pytest.approx(2700)
    order = sorted(r.elo, key=r.elo.get)
    assert order == ["random", "weak", "mid", "strong"]
    assert r.low["mid"] < r.elo["mid"] < r.high["mid"]
    assert r.low["strong"] == pytest.approx(2700)  # the anchor is fixed
    assert 0 < r.adv < 200  # black's true advantage here is 60 Elo
    assert r.draw_elo >= 0 and 0 < r.scale <= 1
    d = r.as_dict()
    assert set(d["ratings"]["mid"]) == {"elo", "low", "high"}


def test_elo_scale_matches_bayeselo_default():
    assert elo_scale(97.3) == pytest.approx(0.9255, abs=1e-4)
    assert elo_scale(0.0) == 1.0


def test_more_games_narrow_the_interval():
    s = {"x": 0, "y": 200}
    few = fit_ratings(_games(s, 10, seed=3), anchor=("x", 0))
    many = fit_ratings(_games(s, 200, seed=3), anchor=("x", 0))
    assert (many.high["y"] - many.low["y"]) < 0.5 * (few.high["y"] - few.low["y"])


def test_win_matrix_and_bad_input():
    names, m = win_matrix([("a", "b", "B"), ("b", "a", "B"), ("a", "b", None)])
    assert names == ["a", "b"] and m[0][1] == pytest.approx(0.5) and np.isnan(m[0][0])
    with pytest.raises(ValueError):
        fit_ratings([("a", "b", "X")])
    with pytest.raises(ValueError, match="anchor"):
        fit_ratings([("a", "b", "B")], anchor=("zz", 1))


def test_likelihood_of_superiority():
    s = {"x": 0, "y": 60, "z": 600}
    r = fit_ratings(_games(s, 40, seed=4), anchor=("x", 0))
    assert r.los["z"]["x"] > 0.999 and r.los["x"]["z"] < 0.001
    for a in s:
        for b in s:
            if a != b:
                assert r.los[a][b] + r.los[b][a] == pytest.approx(1.0)
    # a small gap from few games is uncertain, and more games make it surer
    few = fit_ratings(_games({"x": 0, "y": 120}, 4, seed=5), anchor=("x", 0))
    many = fit_ratings(_games({"x": 0, "y": 120}, 400, seed=5), anchor=("x", 0))
    assert 0.02 < few.los["y"]["x"] < 0.98 and many.los["y"]["x"] > 0.99
    # against a direct Laplace computation: LOS = Phi(diff / sd) for the two-player case (anchor fixed)
    d = (many.elo["y"] - many.elo["x"]) / ((many.high["y"] - many.low["y"]) / (2 * 1.96))
    assert many.los["y"]["x"] == pytest.approx(0.5 * (1 + math.erf(d / math.sqrt(2))), rel=1e-6)
