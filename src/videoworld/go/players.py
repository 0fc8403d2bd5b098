"""One protocol for every player, neural or engine: ``genmove(board, colour) -> point``.

Specs name players on the command line: ``random``, ``gnugo:LEVEL``, ``pachi:PLAYOUTS``, ``katago``
(optional). ``genmove`` returns a flat point, ``PASS``, or ``RESIGN``. ``make_player`` also accepts
specs registered by other packages (the neural players) through ``register_player``.
"""

from __future__ import annotations

import abc
import random
from typing import Callable

from ..errors import BadValue
from ..registry import Registry
from ..specs import parse_spec
from .board import PASS, Board
from .coords import colour_to_str, from_gtp, to_gtp
from .engines import PACHI_MIN_PLAYOUTS, find_gnugo, find_katago, find_pachi
from .gtp import EngineError, GTPClient, GTPError

RESIGN = -2


class Player(abc.ABC):
    """What every player provides. ``genmove`` is required; the rest has defaults that a player overrides
    when it has the thing (engines count restarts, neural players count resamples and fall back, the
    videoworld layouts can show what they imagine)."""

    name: str = "player"
    restarts: int = 0  # times the engine behind the player was restarted (engines)
    last_fallback: bool = False  # the last move was the reader's best legal move, not a sample (neural)
    stats: dict | None = None  # moves, first-sample legal, resamples, failures (neural); None: not counted
    imagine = None  # ``imagine(board, colour) -> boards``: the future the player imagines, or None

    @abc.abstractmethod
    def genmove(self, board: Board, colour: int) -> int:
        """The move for ``colour`` on ``board``: a flat point, ``PASS`` or ``RESIGN``."""

    def reset(self) -> None:
        """Forget per-game state (a new game starts); by default a player keeps none."""
        return None

    def close(self) -> None:
        """Release what the player holds (an engine process); by default it holds nothing."""
        return None


class RandomPlayer(Player):
    """Uniform over legal moves, never filling its own one-point eyes; passes when nothing is left."""

    def __init__(self, seed: int | None = None):
        self.name = "random"
        self.seed = seed
        self.rng = random.Random(seed)

    def genmove(self, board: Board, colour: int) -> int:
        moves = [p for p in board.legal_moves(colour) if not board.is_eye(p, colour)]
        return self.rng.choice(moves) if moves else PASS

    def reset(self) -> None:
        self.rng = random.Random(self.seed)


class EnginePlayer(Player):
    """A GTP engine as a player. The engine's board is kept in sync with ours move by move.

    If the engine dies or hangs it is restarted and the position replayed (``restarts`` counts them).
    """

    def __init__(self, name: str, argv: list[str], timeout: float = 120.0, log_path=None, cwd=None):
        self.name = name
        self.client = GTPClient(argv, name=name, timeout=timeout, log_path=log_path, cwd=cwd)
        self._sent: list[tuple[int, int]] | None = None
        self._size = None
        self._komi = None
        self.restarts = 0

    def _sync(self, board: Board) -> None:
        # setup stones go first, as plays: every group keeps a liberty in the final setup, and stones
        # only take liberties away, so no intermediate play captures or is suicide
        hist = board.setup_stones + board.history
        sent = self._sent
        if (sent is None or self._size != board.size or self._komi != board.komi
                or len(sent) > len(hist) or hist[: len(sent)] != sent):
            self.client.send(f"boardsize {board.size}")
            self.client.send("clear_board")
            self.client.send(f"komi {board.komi:g}")
            self._size, self._komi, sent = board.size, board.komi, []
            self._sent = sent
        for colour, point in hist[len(sent):]:
            self.client.send(f"play {colour_to_str(colour)} {to_gtp(point, board.size)}")
            sent.append((colour, point))

    def _with_restart(self, fn):
        try:
            return fn()
        except EngineError:
            self.restarts += 1
            self.client.restart()
            self._sent = None
            return fn()

    def genmove(self, board: Board, colour: int) -> int:
        def go():
            self._sync(board)
            answer = self.client.send(f"genmove {colour_to_str(colour)}").strip().lower()
            if answer == "resign":
                return RESIGN
            try:
                point = from_gtp(answer, board.size)
            except ValueError:
                raise EngineError(self.name, f"genmove {colour_to_str(colour)}", f"bad vertex {answer!r}") from None
            self._sent.append((colour, point))
            return point

        return self._with_restart(go)

    def dead_stones(self, board: Board) -> list[int]:
        """The engine's ``final_status_list dead`` for ``board``."""
        def go():
            self._sync(board)
            answer = self.client.send("final_status_list dead")
            return [from_gtp(v, board.size) for v in answer.split()]

        return self._with_restart(go)

    def send(self, command: str, board: Board | None = None, timeout: float | None = None) -> str:
        """Send any GTP command (after syncing ``board`` if given)."""
        def go():
            if board is not None:
                self._sync(board)
            return self.client.send(command, timeout=timeout)

        return self._with_restart(go)

    def reset(self) -> None:
        self._sent = None

    def close(self) -> None:
        self.client.close()


def gnugo_argv(level: int = 10, seed: int | None = None) -> list[str]:
    path = find_gnugo()
    if path is None:
        raise EngineError("gnugo", "<start>", "GNU Go not found (run `videoworld engines --install`)")
    argv = [path, "--mode", "gtp", "--level", str(level), "--chinese-rules"]
    if seed is not None:
        argv += ["--seed", str(seed)]
    return argv


def pachi_argv(playouts: int = 1000, seed: int | None = None, threads: int = 1) -> list[str]:
    path = find_pachi()
    if path is None:
        raise EngineError("pachi", "<start>", "Pachi not found (run `videoworld engines --install`)")
    if playouts < PACHI_MIN_PLAYOUTS:
        raise BadValue(f"pachi needs at least {PACHI_MIN_PLAYOUTS} playouts, got {playouts}")
    argv = [path, "-t", f"={playouts}", f"threads={threads},pondering=0"]  # one comma-separated arg: reproducible
    if seed is not None:
        argv += ["-s", str(seed)]
    return argv


def katago_argv(path: str | None = None, model: str | None = None, config: str | None = None) -> list[str]:
    path = path or find_katago()
    if path is None:
        raise EngineError("katago", "<start>", "KataGo not found on PATH (give --katago PATH)")
    argv = [path, "gtp"]
    if model:
        argv += ["-model", model]
    if config:
        argv += ["-config", config]
    return argv


# ``factory(arg: str | None, seed: int | None) -> Player`` per kind beyond the engines; the neural and
# katanet players register themselves when first asked for
PLAYERS: Registry[Callable[..., Player]] = Registry(
    "player", builtin=("random", "gnugo:LEVEL", "pachi:PLAYOUTS", "katago"),
    lazy={"katanet": "videoworld.agent.katanet", "policy": "videoworld.agent.policy",
          **dict.fromkeys(("videoworld", "video", "state"), "videoworld.agent.players")})
register_player = PLAYERS.register


def make_player(spec: str, seed: int | None = None, timeout: float = 120.0, log_path=None) -> Player:
    """Build a player from its spec (``random``, ``gnugo:5``, ``pachi:1000``, ``katago[:MODEL]``, ``katanet``, ...)."""
    kind, arg = parse_spec(spec)
    try:
        if kind == "random":
            return RandomPlayer(seed)
        if kind == "gnugo":
            return EnginePlayer(spec, gnugo_argv(int(arg or 10), seed), timeout, log_path)
        if kind == "pachi":
            return EnginePlayer(spec, pachi_argv(int(arg or 1000), seed), timeout, log_path)
        if kind == "katago":
            return EnginePlayer(spec, katago_argv(model=arg), timeout, log_path)
    except ValueError as e:
        raise BadValue(f"bad player spec {spec!r}: {e}") from None
    return PLAYERS.require(kind, spec)(arg, seed)


__all__ = ["Player", "RandomPlayer", "EnginePlayer", "make_player", "register_player", "RESIGN", "PASS",
           "EngineError", "GTPError", "PLAYERS", "parse_spec"]
