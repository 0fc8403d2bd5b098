"""SGF and the authors' Video-GoBench JSON, read into ``GameRecord`` and written back (SGF via sgfmill)."""

from __future__ import annotations

import json

from sgfmill import sgf as _sgf

from .board import BLACK, MAX_SIZE, PASS, WHITE
from .coords import colour_from_str, from_rc, from_sgfmill, to_sgfmill
from .records import GameRecord, RecordError


def _line_of_move(text: str, move_number: int) -> int | None:
    """Line (1-based) of the ``move_number``-th B[]/W[] property in raw SGF text, if it can be found."""
    count, i, line = 0, 0, 1
    while i < len(text):
        ch = text[i]
        if ch == "\n":
            line += 1
        elif ch == "[":
            j = i + 1
            while j < len(text) and text[j] != "]":
                if text[j] == "\\":
                    j += 1
                if j < len(text) and text[j] == "\n":
                    line += 1
                j += 1
            i = j
        elif ch in "BW" and i + 1 < len(text) and text[i + 1] == "[" and not text[i - 1 : i].isalpha():
            count += 1
            if count == move_number:
                return line
        i += 1
    return None


def read_sgf(data: bytes | str, name: str = "<sgf>", check: bool = True) -> GameRecord:
    """Parse one SGF game (main line only). Raises ``RecordError`` naming ``name``, line and reason."""
    raw = data.encode() if isinstance(data, str) else data
    try:
        game = _sgf.Sgf_game.from_bytes(raw)
    except ValueError as e:
        raise RecordError(name, f"malformed SGF: {e}") from None
    try:
        size = game.get_size()
        if not 2 <= size <= MAX_SIZE:
            raise RecordError(name, f"board size {size} is not supported (2..{MAX_SIZE})")
        root = game.get_root()
        komi = float(game.get_komi())
        blacks, whites, _ = root.get_setup_stones()
        rec = GameRecord(
            size=size,
            komi=komi,
            setup_black=sorted(from_sgfmill(m, size) for m in blacks),
            setup_white=sorted(from_sgfmill(m, size) for m in whites),
            result=root.get("RE") if root.has_property("RE") else "",
            black=root.get("PB") if root.has_property("PB") else "",
            white=root.get("PW") if root.has_property("PW") else "",
            rules=(root.get("RU") if root.has_property("RU") else "").lower(),
            name=name,
        )
        if root.has_property("PL"):
            rec.first = colour_from_str(root.get("PL"))
        if root.has_property("SO"):
            rec.source = root.get("SO")
        for node in game.get_main_sequence()[1:]:
            colour, move = node.get_move()
            if colour is None:
                if node.has_setup_stones():
                    raise RecordError(name, "setup stones after the first move are not supported", move=len(rec.moves) + 1)
                continue
            rec.moves.append((BLACK if colour == "b" else WHITE, from_sgfmill(move, size)))
        if rec.moves:
            rec.first = rec.moves[0][0]
    except RecordError:
        raise
    except ValueError as e:
        raise RecordError(name, f"bad SGF property: {e}") from None
    if check:
        try:
            rec.replay()
        except RecordError as e:
            text = raw.decode("utf-8", errors="replace")
            raise RecordError(name, e.reason, move=e.move, line=_line_of_move(text, e.move)) from None
    return rec


def write_sgf(rec: GameRecord, application: str = "videoworld") -> bytes:
    """SGF bytes for a record (FF[4], with KM, RU, RE, PB, PW, setup stones and every move)."""
    game = _sgf.Sgf_game(size=rec.size)
    root = game.get_root()
    root.set("KM", rec.komi)
    root.set("AP", (application, "1"))
    if rec.rules:
        root.set("RU", rec.rules.capitalize())
    for prop, val in (("RE", rec.result), ("PB", rec.black), ("PW", rec.white), ("SO", rec.source)):
        if val:
            root.set(prop, val)
    if rec.setup_black or rec.setup_white:
        root.set_setup_stones(
            [to_sgfmill(p, rec.size) for p in rec.setup_black], [to_sgfmill(p, rec.size) for p in rec.setup_white]
        )
        if rec.first == WHITE and (not rec.moves):
            root.set("PL", "w")
    for colour, point in rec.moves:
        node = game.extend_main_sequence()
        node.set_move("b" if colour == BLACK else "w", to_sgfmill(point, rec.size))
    return game.serialise()


def read_gobench_json(data: bytes | str, name: str = "<json>", size: int = 9, komi: float = 7.5, check: bool = True):
    """The authors' Video-GoBench annotation format -> list of ``GameRecord``.

    ``{"battles": [{"idx": .., "moves": [[[r, c], "b"|"w"], ...], "captured": .., "extra_moves": ..}]}``;
    ``[r, c]`` counts rows from the top; a pass is ``null``, ``[]`` or a negative coordinate.
    Returns ``(records, errors)``: one bad battle is reported, not fatal to the file.
    """
    try:
        doc = json.loads(data)
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        line = getattr(e, "lineno", None)
        raise RecordError(name, f"malformed JSON: {e}", line=line) from None
    battles = doc.get("battles") if isinstance(doc, dict) else doc
    if not isinstance(battles, list):
        raise RecordError(name, "expected an object with a 'battles' list")
    records, errors = [], []
    for i, battle in enumerate(battles):
        label = f"{name}#{battle.get('idx', i) if isinstance(battle, dict) else i}"
        try:
            if not isinstance(battle, dict) or not isinstance(battle.get("moves"), list):
                raise RecordError(label, "battle without a 'moves' list")
            rec = GameRecord(size=size, komi=komi, name=label)
            for k, entry in enumerate(battle["moves"]):
                try:
                    rc, colour = entry
                    c = colour_from_str(colour)
                    if rc is None or len(rc) == 0 or min(rc) < 0:
                        point = PASS
                    else:
                        point = from_rc(int(rc[0]), int(rc[1]), size)
                except (TypeError, ValueError) as e:
                    raise RecordError(label, f"bad move entry {entry!r}: {e}", move=k + 1) from None
                rec.moves.append((c, point))
            if rec.moves:
                rec.first = rec.moves[0][0]
            if check:
                rec.replay()
            records.append(rec)
        except RecordError as e:
            errors.append(e)
    return records, errors
