"""A GTP v2 engine serving any ``Player`` (``videoworld gtp --player SPEC``), for GoGui, Sabaki, matches.

Handlers are ``cmd_<name>(self, *args) -> str`` methods; a handler raises ``GTPFailure(reason)`` for a
``? reason`` answer. The server reads stdin and writes stdout; it opens a TCP port only when asked
(``serve_tcp``, ``videoworld gtp --port N``), bound to the loopback interface unless ``--host`` says
otherwise. Input is preprocessed as the GTP spec says (control characters dropped, tabs to
spaces, comments removed, empty lines ignored, optional numeric id echoed back). Nothing a controller
sends can stop the server except ``quit`` or the end of its input.
"""

from __future__ import annotations

import re
import sys

from .board import BLACK, EMPTY, PASS, WHITE, Board, IllegalMove
from .coords import board_to_ascii, colour_from_str, from_gtp, to_gtp
from .players import RESIGN, EnginePlayer, Player

MAX_LINE = 4096
_CTRL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f]")


class GTPFailure(Exception):
    """A command that fails: answered ``? <reason>``."""


class GTPEngine:
    def __init__(self, player: Player, name: str = "videoworld", version: str = "0.1.0", komi: float = 7.5,
                 size: int = 9, superko: bool = False, log=None):
        self.player, self.engine_name, self.engine_version = player, name, version
        self.komi, self.superko = komi, superko
        self.board = Board(size, komi=komi, superko=superko)
        self.moves: list[tuple[int, int]] = []
        self.log = log
        self.quit = False

    # ---------------------------------------------------------------- dispatch
    def commands(self) -> list[str]:
        return sorted(n[4:] for n in dir(self) if n.startswith("cmd_"))

    def handle(self, raw: str | bytes) -> str | None:
        """One input line -> the full answer text (``=... \\n\\n`` or ``?... \\n\\n``), or None for no answer."""
        if isinstance(raw, bytes):
            raw = raw.decode("utf-8", "replace")
        if len(raw) > MAX_LINE:
            return "? syntax error (line too long)\n\n"
        line = _CTRL.sub("", raw.replace("\t", " ")).split("#", 1)[0].strip()
        if not line:
            return None
        parts = line.split()
        cid = ""
        if parts[0].isdigit():
            cid, parts = parts[0], parts[1:]
            if not parts:
                return f"?{cid} syntax error (id without command)\n\n"
        cmd, args = parts[0].lower(), parts[1:]
        handler = getattr(self, f"cmd_{cmd}", None) if re.fullmatch(r"[a-z_][a-z0-9_-]*", cmd) else None
        if handler is None:
            return f"?{cid} unknown command\n\n"
        try:
            out = handler(*args)
        except GTPFailure as e:
            return f"?{cid} {e}\n\n"
        except TypeError:
            return f"?{cid} syntax error (wrong number of arguments)\n\n"
        except Exception as e:  # noqa: BLE001 - a bug in one command must not kill the engine
            if self.log:
                print(f"[gtp] internal error in {cmd}: {type(e).__name__}: {e}", file=self.log, flush=True)
            return f"?{cid} internal error: {type(e).__name__}: {e}\n\n"
        out = "" if out is None else str(out)
        return f"={cid} {out}".rstrip(" ") + "\n\n"

    def serve(self, stdin=None, stdout=None) -> None:
        stdin = stdin or sys.stdin.buffer
        stdout = stdout or sys.stdout
        while True:
            raw = stdin.readline(MAX_LINE + 1)  # bounded: a line without end cannot fill the memory
            if not raw:
                break
            if len(raw) > MAX_LINE and not raw.endswith(b"\n"):
                while raw and not raw.endswith(b"\n"):  # skip the rest of the long line
                    raw = stdin.readline(1 << 16)
                raw = b"x" * (MAX_LINE + 1)
            answer = self.handle(raw)
            if answer is not None:
                stdout.write(answer)
                stdout.flush()
            if self.quit:
                break

    def serve_tcp(self, host: str = "127.0.0.1", port: int = 0, log=None, connections: int | None = None) -> None:
        """Serve GTP on a TCP port (only when asked: ``videoworld gtp --port``), loopback by default. One
        controller at a time; each connection starts from an empty board; ``connections`` limits how many."""
        import socket

        with socket.create_server((host, port)) as srv:
            print(f"[gtp] listening on {host}:{srv.getsockname()[1]}", file=log or sys.stderr, flush=True)
            served = 0
            while connections is None or served < connections:
                conn, peer = srv.accept()
                with conn, conn.makefile("rb") as rfile, conn.makefile("w", encoding="utf-8", newline="\n") as wfile:
                    self.moves, self.quit = [], False
                    self._rebuild()
                    try:
                        self.serve(rfile, wfile)
                    except (ConnectionError, OSError) as e:
                        print(f"[gtp] connection from {peer[0]} closed: {e}", file=log or sys.stderr, flush=True)
                served += 1

    # ---------------------------------------------------------------- helpers
    @staticmethod
    def _colour(s: str) -> int:
        try:
            return colour_from_str(s)
        except ValueError:
            raise GTPFailure("syntax error (invalid color)") from None

    def _vertex(self, s: str) -> int:
        try:
            return from_gtp(s, self.board.size)
        except ValueError:
            raise GTPFailure("syntax error (invalid vertex)") from None

    def _rebuild(self) -> None:
        self.board = Board(self.board.size, komi=self.komi, superko=self.superko)
        for colour, point in self.moves:
            self.board.play(point, colour)

    # ---------------------------------------------------------------- administrative
    def cmd_protocol_version(self):
        return "2"

    def cmd_name(self):
        return self.engine_name

    def cmd_version(self):
        return self.engine_version

    def cmd_known_command(self, name):
        return "true" if name.lower() in self.commands() else "false"

    def cmd_list_commands(self):
        return "\n".join(self.commands())

    def cmd_quit(self):
        self.quit = True
        return ""

    # ---------------------------------------------------------------- setup
    def cmd_boardsize(self, size):
        if not size.isdigit():
            raise GTPFailure("syntax error (boardsize not an integer)")
        n = int(size)
        if not 2 <= n <= 19:
            raise GTPFailure("unacceptable size")
        self.board = Board(n, komi=self.komi, superko=self.superko)
        self.moves = []
        self.player.reset()
        return ""

    def cmd_clear_board(self):
        self.board = Board(self.board.size, komi=self.komi, superko=self.superko)
        self.moves = []
        self.player.reset()
        return ""

    def cmd_komi(self, value):
        try:
            self.komi = float(value)
        except ValueError:
            raise GTPFailure("syntax error (komi not a float)") from None
        self.board.komi = self.komi
        return ""

    # ---------------------------------------------------------------- play
    def cmd_play(self, colour, vertex):
        c, p = self._colour(colour), self._vertex(vertex)
        try:
            self.board.play(p, c)
        except IllegalMove:
            raise GTPFailure("illegal move") from None
        self.moves.append((c, p))
        return ""

    def cmd_genmove(self, colour):
        c = self._colour(colour)
        move = self.player.genmove(self.board, c)
        if move == RESIGN:
            return "resign"
        if move != PASS and not self.board.is_legal(move, c):
            if self.log:
                print(f"[gtp] {self.player.name} proposed illegal {to_gtp(move, self.board.size)}; passing",
                      file=self.log, flush=True)
            move = PASS
        elif self.log and self.player.last_fallback:
            print(f"[gtp] {self.player.name} read no legal move from its samples; playing its reader's best legal "
                  f"move {to_gtp(move, self.board.size)}", file=self.log, flush=True)
        self.board.play(move, c)
        self.moves.append((c, move))
        return to_gtp(move, self.board.size)

    def cmd_undo(self):
        if not self.moves:
            raise GTPFailure("cannot undo")
        self.moves.pop()
        self._rebuild()
        self.player.reset()
        return ""

    # ---------------------------------------------------------------- inspection
    def cmd_showboard(self):
        b = self.board
        return "\n" + board_to_ascii(b, labels=True) + f"\nto play: {'black' if b.to_play == BLACK else 'white'}" \
            + f", captures B {b.captures[BLACK]} W {b.captures[WHITE]}"

    def _dead(self) -> list[int]:
        if isinstance(self.player, EnginePlayer):
            return self.player.dead_stones(self.board)
        return []

    def cmd_final_score(self):
        return self.board.score(self._dead()).result()

    def cmd_final_status_list(self, status):
        status = status.lower()
        dead = set(self._dead())
        stones = [p for p, s in enumerate(self.board.stones) if s != EMPTY]
        if status == "dead":
            pts = sorted(dead)
        elif status == "alive":
            pts = [p for p in stones if p not in dead]
        elif status == "seki":
            pts = []
        else:
            raise GTPFailure("syntax error (status must be alive, dead or seki)")
        return " ".join(to_gtp(p, self.board.size) for p in pts)


__all__ = ["GTPEngine", "GTPFailure"]
