"""Ratings from game results: the BayesElo model (Coulom's ``bayeselo``), fitted by maximum a posteriori.

For a game between ``first`` (Black, who moves first) and ``second`` (White), with ratings in Elo:

    f(D) = 1 / (1 + 10^(D / 400))
    P(first wins)  = f(e_second - e_first - adv + drawElo)
    P(second wins) = f(e_first - e_second + adv + drawElo)
    P(draw)        = 1 - P(first wins) - P(second wins)

The prior is ``prior`` virtual draws between every pair of players that met (bayeselo's default 2),
half with each colour; when the games hold no draw, drawElo is 0 and each virtual draw counts as half
a win and half a loss (at drawElo 0 a draw has probability 0). ``adv`` (first-move advantage) and ``drawElo`` are fixed or estimated from the
games (bayeselo's ``mm 1 1``): Go with komi 7.5 has no draws, so a fixed drawElo of 97.3 would distort
the gaps. Ratings are reported like bayeselo's: ``EloScale * rating`` with ``x = 10^(-drawElo/400)``,
``EloScale = 4x / (1 + x)^2`` (1 when drawElo is 0), shifted so that the anchor has its stated Elo.
95% intervals come from the Laplace approximation (inverse Hessian) with the anchor held fixed, and so
does bayeselo's *likelihood of superiority* ``los[a][b]`` = P(rating a > rating b) = Phi(diff / sd(diff)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from ..errors import BadValue

LN10_400 = math.log(10) / 400


@dataclass(frozen=True)
class Ratings:
    elo: dict  # name -> rating (anchored, scaled)
    low: dict  # name -> 95% interval
    high: dict
    adv: float
    draw_elo: float
    scale: float
    games: int
    los: dict = None  # name -> name -> P(row is stronger than column)
    anchor: tuple | None = None  # (name, elo) held fixed, or None (ratings centred on their mean)

    def as_dict(self) -> dict:
        return {"ratings": {n: {"elo": self.elo[n], "low": self.low[n], "high": self.high[n]} for n in self.elo},
                "adv": self.adv, "draw_elo": self.draw_elo, "elo_scale": self.scale, "games": self.games,
                "los": self.los, "anchor": list(self.anchor) if self.anchor else None}


def elo_scale(draw_elo: float) -> float:
    x = 10 ** (-draw_elo / 400)
    return 4 * x / (1 + x) ** 2


def _log_f(d: torch.Tensor) -> torch.Tensor:
    """log f(D) = -log(1 + 10^(D/400)), stable."""
    return -torch.nn.functional.softplus(d * LN10_400)


def _neg_log_post(r, adv, draw, first, second, outcome, weight):
    p1 = _log_f(r[second] - r[first] - adv + draw)  # log P(first wins)
    p2 = _log_f(r[first] - r[second] + adv + draw)  # log P(second wins)
    pd = torch.log1p(-(p1.exp() + p2.exp()).clamp(max=1 - 1e-12))  # log P(draw)
    ll = torch.where(outcome == 1, p1, torch.where(outcome == 2, p2, pd))
    return -(ll * weight).sum()


def _observations(games, idx: dict, prior: float, draw_elo: float | None) -> tuple[torch.Tensor, ...]:
    """(first, second, outcome, weight) per game, then the prior's virtual games: between every pair that
    met, ``prior`` virtual draws, half with each colour (at drawElo 0, where a draw cannot happen, half a
    win and half a loss instead)."""
    first, second, outcome, weight = [], [], [], []
    for b, w, win in games:
        if win not in ("B", "W", None):
            raise BadValue(f"winner must be 'B', 'W' or None, got {win!r}")
        first.append(idx[b])
        second.append(idx[w])
        outcome.append({"B": 1, "W": 2, None: 0}[win])
        weight.append(1.0)
    pairs = {tuple(sorted((idx[b], idx[w]))) for b, w, _ in games if b != w}
    for i, j in sorted(pairs):
        for a, c in ((i, j), (j, i)):
            if draw_elo == 0.0:
                first += [a, a]
                second += [c, c]
                outcome += [1, 2]
                weight += [prior / 4, prior / 4]
            else:
                first.append(a)
                second.append(c)
                outcome.append(0)
                weight.append(prior / 2)
    return (torch.tensor(first), torch.tensor(second), torch.tensor(outcome),
            torch.tensor(weight, dtype=torch.float64))


def _minimise(objective, size: int, iters: int) -> torch.Tensor:
    theta = torch.zeros(size, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.LBFGS([theta], lr=1, max_iter=iters, tolerance_grad=1e-10, tolerance_change=1e-12,
                            line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = objective(theta)
        loss.backward()
        return loss

    opt.step(closure)
    return theta.detach()


def _covariance(objective, theta: torch.Tensor, n: int, fixed: int) -> torch.Tensor:
    """Laplace approximation: the inverse Hessian over the free ratings (``fixed`` held) at the optimum."""
    free = [i for i in range(n) if i != fixed]

    def obj_free(x):
        return objective(theta.clone().index_put((torch.tensor(free),), x))

    h = torch.autograd.functional.hessian(obj_free, theta[free].clone())
    cov = torch.zeros(n, n, dtype=torch.float64)
    try:
        cov[torch.tensor(free)[:, None], torch.tensor(free)[None]] = torch.linalg.inv(h)
    except RuntimeError:
        cov[free, free] = float("inf")
    return cov


def fit_ratings(games: list[tuple[str, str, str | None]], anchor: tuple[str, float] | None = None,
                prior: float = 2.0, adv: float | None = None, draw_elo: float | None = None,
                iters: int = 200) -> Ratings:
    """``games``: ``(black, white, winner)`` with winner ``"B"``, ``"W"`` or None (draw).

    ``adv`` / ``draw_elo``: fixed values, or None to estimate them. ``anchor``: ``(name, elo)``; by
    default ratings are centred on 0.
    """
    names = sorted({g[0] for g in games} | {g[1] for g in games})
    if len(names) < 2:
        raise BadValue("need games between at least two players")
    idx = {n: i for i, n in enumerate(names)}
    if draw_elo is None and not any(win is None for _, _, win in games):
        draw_elo = 0.0  # no draws: the likelihood is maximal at drawElo = 0 (and the scale is 1)
    first, second, outcome, weight = _observations(games, idx, prior, draw_elo)
    n = len(names)
    if anchor is not None and anchor[0] not in idx:
        raise BadValue(f"anchor {anchor[0]!r} played no game (players: {', '.join(names)})")
    ai = idx[anchor[0]] if anchor is not None else None

    def unpack(theta):
        r = theta[:n]
        r = r - (r[ai] if ai is not None else r.mean())  # the anchor (or the mean) at 0
        a = theta[n] if adv is None else torch.tensor(float(adv), dtype=theta.dtype)
        d = torch.nn.functional.softplus(theta[n + 1]) * 100 if draw_elo is None else torch.tensor(float(draw_elo), dtype=theta.dtype)
        return r, a, d

    def objective(theta):
        r, a, d = unpack(theta)
        return _neg_log_post(r, a, d, first, second, outcome, weight)

    theta = _minimise(objective, n + 2, iters)
    r, a, d = unpack(theta)
    d_val = float(d)
    scale = elo_scale(d_val)
    cov = _covariance(objective, theta, n, ai if ai is not None else n - 1)
    sd = cov.diagonal().clamp(min=0).sqrt()
    shift = anchor[1] if anchor is not None else 0.0
    elo = {nm: float(r[i]) * scale + shift for nm, i in idx.items()}
    half = {nm: 1.96 * float(sd[i]) * scale for nm, i in idx.items()}
    los = {a_: {b_: _los(r, cov, idx[a_], idx[b_]) for b_ in names if b_ != a_} for a_ in names}
    return Ratings(elo=elo, low={k: elo[k] - half[k] for k in elo}, high={k: elo[k] + half[k] for k in elo},
                   adv=float(a), draw_elo=d_val, scale=scale, games=len(games), los=los,
                   anchor=(anchor[0], float(anchor[1])) if anchor is not None else None)


def _los(r: torch.Tensor, cov: torch.Tensor, i: int, j: int) -> float:
    var = float(cov[i, i] + cov[j, j] - 2 * cov[i, j])
    diff = float(r[i] - r[j])
    if not math.isfinite(var) or var <= 0:
        return 0.5 if diff == 0 else float(diff > 0)
    return 0.5 * (1 + math.erf(diff / math.sqrt(2 * var)))


def win_matrix(games: list[tuple[str, str, str | None]]) -> tuple[list[str], list[list[float]]]:
    """Names and the share of games row beat column (draws count half; NaN when they never met)."""
    names = sorted({g[0] for g in games} | {g[1] for g in games})
    won = {(a, b): 0.0 for a in names for b in names}
    played = dict.fromkeys(won, 0)
    for b, w, win in games:
        for x, y in ((b, w), (w, b)):
            played[(x, y)] += 1
        if win is None:
            won[(b, w)] += 0.5
            won[(w, b)] += 0.5
        else:
            won[(b, w) if win == "B" else (w, b)] += 1
    return names, [[won[(a, b)] / played[(a, b)] if played[(a, b)] else float("nan") for b in names] for a in names]
