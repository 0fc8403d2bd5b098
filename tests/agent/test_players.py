import pytest
import torch

from videoworld.data.tokens import tokenize
from videoworld.go.board import PASS, Board
from videoworld.models.checkpoint import save_model_file
from videoworld.models.ldm import LatentDynamicsModel, LDMConfig
from videoworld.models.tokenizer import FrameTokenizer, TokenizerConfig
from videoworld.train.recipes import get_recipe, run


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    from tests_support import random_store

    tmp = tmp_path_factory.mktemp("agent")
    store = random_store(tmp / "games")
    torch.manual_seed(0)
    tcfg = TokenizerConfig(image_size=16, grid=4, width=8, channel_mult=(1, 2))
    lcfg = LDMConfig(image_size=16, horizon=3, width=8, channel_mult=(1, 2), dim=32, heads=2, depth=1)
    save_model_file(tmp / "tok.safetensors", "tokenizer", tcfg, FrameTokenizer(tcfg).state_dict())
    save_model_file(tmp / "ldm.safetensors", "ldm", lcfg, LatentDynamicsModel(lcfg).state_dict())
    from videoworld.models.checkpoint import load_model

    tok, ldm = load_model(tmp / "tok.safetensors")[0], load_model(tmp / "ldm.safetensors")[0]
    tokenize(tok, ldm, store, tmp / "tokens", sources={"tokenizer": str(tmp / "tok.safetensors"),
                                                       "ldm": str(tmp / "ldm.safetensors")}, progress=False,
             colours="both")
    out = {}
    for layout in ("videoworld", "video", "state", "videoworld-digits", "state-relative", "videoworld-relative"):
        kind, _, option = layout.partition("-")
        data = {"layout": kind, "context": 3, "vocab": "digits" if option == "digits" else None,
                "relative": option == "relative" or None}
        r = get_recipe("transformer", "tiny", data=data, steps=3, batch_size=4, eval_every=0)
        run("transformer", r, tmp / "tokens", tmp / layout, progress=False)
        out[layout] = tmp / layout
    return out


@pytest.mark.parametrize("layout", ["videoworld", "video", "state", "videoworld-digits", "state-relative",
                                    "videoworld-relative"])
def test_neural_players_return_legal_moves_and_count_resamples(runs, layout):
    from videoworld.agent.players import register
    from videoworld.go.players import make_player

    register()
    run_dir, layout = runs[layout], layout.split("-")[0]
    p = make_player(f"{layout}:{run_dir}@retries=2@temperature=1.0", seed=1)
    b = Board(9)
    for mv in (40, 41, 30):
        b.play(mv)
    for reader in ("board", "stone", "pixels"):
        p.reader = reader
        m = p.genmove(b, b.to_play)
        assert m == PASS or b.is_legal(m)
    assert p.stats["moves"] == 3 and 0 <= p.stats["resamples"] <= 3 * 2
    with pytest.raises(ValueError, match="asked for"):
        make_player(f"{'state' if layout != 'state' else 'video'}:{run_dir}")
    with pytest.raises(ValueError, match="unknown neural player option"):
        make_player(f"{layout}:{run_dir}@colour=3")


@pytest.mark.parametrize("layout", ["state-relative", "videoworld-relative"])
def test_a_relative_player_sees_the_game_from_a_side(runs, layout):
    """A relative state model reads the cells as the side to move sees them; a relative videoworld model draws its
    prompt with its window's first side to move as black. Either way a position and its colour-swapped twin (the
    other side to move) are the same prompt, so the same draws; imagined boards come back in black and white."""
    from videoworld.agent.players import register
    from videoworld.go.players import make_player

    register()
    kind, moves = layout.split("-")[0], []
    for black, white, colour in (([40, 30], [41], 2), ([41], [40, 30], 1)):
        b = Board(9)
        b.setup(black=black, white=white)
        b.to_play = colour
        p = make_player(f"{kind}:{runs[layout]}@retries=0@reader=board", seed=3)
        assert p.perspective(b, colour) == (1 if kind == "state" else colour)  # video: the one frame's side
        moves.append([p.genmove(b, colour) for _ in range(3)])
        assert all(set(x.ravel().tolist()) <= {0, 1, 2} for x in p.imagine(b, colour))
    assert moves[0] == moves[1]


@pytest.mark.parametrize("layout", ["videoworld", "video", "state-relative"])
def test_imagined_boards(runs, layout):
    """``imagine``: H boards decoded from one sampled step's codes (videoworld), else the one generated board."""
    from videoworld.agent.players import register
    from videoworld.go.play import TerminalGame
    from videoworld.go.players import make_player

    register()
    p = make_player(f"{layout.split('-')[0]}:{runs[layout]}", seed=1)
    b = Board(9)
    b.play(40)
    boards = p.imagine(b, b.to_play)
    assert len(boards) == (3 if layout == "videoworld" else 1)
    assert all(x.shape == (9, 9) and set(x.ravel().tolist()) <= {0, 1, 2} for x in boards)
    out = []
    game = TerminalGame(p, write=out.append, read_line=lambda _: "resign")
    game.board = b
    game.imagine()
    assert f"imagines the next {len(boards)} boards" in out[0] and out[1].split()[0] == "+1"


def test_codes_only_sampling_draws_the_same_move_as_the_whole_step(runs):
    """The state player stops after its move token: the same draw as when the board is generated after it."""
    from videoworld.agent.generator import Generator

    gen = Generator.load(runs["state"])
    b = Board(9)
    for mv in (40, 41):
        b.play(mv)
    from videoworld.agent.players import history_states, play_context

    frames, codes = play_context("state", gen.context, None, None, history_states(b), [40, 41], 81)
    prompt = gen.prompt(frames, codes)
    for seed in range(4):
        full = gen.sample([prompt], 9, generator=torch.Generator().manual_seed(seed))
        short = gen.sample([prompt], 9, generator=torch.Generator().manual_seed(seed), codes_only=True)
        assert short["boards"] is None and short["codes"].tolist() == full["codes"].tolist()
    with pytest.raises(ValueError, match="no codes"):
        Generator.load(runs["video"]).sample([prompt], 9, codes_only=True)


def _scripted(player, readings):
    """Replace the player's reader by a script of (move, scores) readings, one per sample."""
    it = iter(readings)
    player._read = lambda board, colour, out, n2, side=1: [next(it) for _ in out["tokens"]]
    return player


def test_passes_are_resampled_and_a_failed_reader_falls_back_to_its_best_legal_move(runs):
    """A pass reading is resampled (``passes=resample``); the player passes only when every legal reading is
    a pass; with no legal reading it plays the reader's best-scored legal move, counts a failure, and the GTP
    engine says so on its log."""
    import io

    import numpy as np

    from videoworld.agent.players import register
    from videoworld.go.players import make_player

    register()
    b = Board(9)
    b.play(40)
    sc = np.zeros(82)
    sc[40], sc[41] = 0.9, 0.5  # 40 is occupied: the best legal reading is 41
    p = make_player(f"video:{runs['video']}@retries=2", seed=1)
    assert _scripted(p, [(PASS, sc), (None, sc), (30, sc)]).genmove(b, 2) == 30
    assert not p.last_fallback and p.stats["first_legal"] == 1 and p.stats["resamples"] == 2
    assert _scripted(p, [(PASS, sc), (40, sc), (PASS, sc)]).genmove(b, 2) == PASS and not p.last_fallback
    assert _scripted(p, [(None, sc), (40, sc), (None, sc)]).genmove(b, 2) == 41 and p.last_fallback
    assert p.stats["failures"] == 1
    from videoworld.go.gtp_engine import GTPEngine

    log = io.StringIO()
    engine = GTPEngine(_scripted(p, [(None, sc)] * 3), log=log)
    engine.handle("play b E5")  # point 40
    assert engine.handle("genmove w") == "= F5\n\n" and "best legal move F5" in log.getvalue()  # point 41
    q = make_player(f"video:{runs['video']}@retries=2@passes=accept", seed=1)
    assert _scripted(q, [(PASS, sc)]).genmove(b, 2) == PASS and q.stats["resamples"] == 0
    with pytest.raises(ValueError, match="passes must be"):
        make_player(f"video:{runs['video']}@passes=never")


def test_state_fallback_reads_the_move_distribution(runs):
    """The state layout's fallback is the model's own move distribution over legal moves."""

    from videoworld.agent.generator import Generator
    from videoworld.agent.players import history_states, play_context

    gen = Generator.load(runs["state"])
    b = Board(9)
    b.play(40)
    frames, codes = play_context("state", gen.context, None, None, history_states(b), [40], 81)
    probs = gen.move_probs(gen.prompt(frames, codes), 81)
    assert probs.shape == (82,) and abs(probs.sum() - 1) < 1e-5 and (probs >= 0).all()


def test_a_moved_run_plays_from_another_working_folder(runs, tmp_path, monkeypatch):
    """A run records its tokenizer and LDM relative to itself: moved together, it opens from anywhere."""
    import shutil

    from videoworld.agent.generator import Generator
    from videoworld.agent.players import register
    from videoworld.go.players import make_player

    register()
    src = runs["videoworld"].parent
    moved = tmp_path / "moved"
    moved.mkdir()
    for name in ("tok.safetensors", "ldm.safetensors", "videoworld"):
        (shutil.copytree if (src / name).is_dir() else shutil.copy)(src / name, moved / name)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    gen = Generator.load(moved / "videoworld")
    assert gen.tokens_meta["tokenizer"].startswith(str(moved)) and gen.tokens_meta["ldm"].startswith(str(moved))
    b = Board(9)
    b.play(40)
    p = make_player(f"videoworld:{moved / 'videoworld'}@reader=board@retries=1", seed=0)
    m = p.genmove(b, 2)
    assert m == PASS or b.is_legal(m, 2)


def test_an_exported_bundle_plays_with_half_precision_weights(runs, tmp_path, monkeypatch):
    """``export_bundle``: float16 files that name their dependencies by file name, players resolved from
    ``bundle.json`` with its default options, the same model up to float16 rounding."""
    import json

    from safetensors import safe_open

    from videoworld.agent.generator import Generator
    from videoworld.agent.players import NeuralPlayer, history_states, play_context
    from videoworld.agent.pretrained import export_bundle, pretrained_player

    src = runs["videoworld"].parent
    models = {"tokenizer": src / "tok.safetensors", "ldm": src / "ldm.safetensors", "videoworld": runs["videoworld"],
              "video": runs["video"], "state": runs["state"]}
    agents = {k: {"model": k, "options": {"reader": "board", "retries": 2}} for k in ("videoworld", "video")}
    agents["state"] = {"model": "state", "options": {"retries": 2}}
    m = export_bundle(models, agents, tmp_path / "bundle")
    assert set(m["files"]) == {f"{k}.safetensors" for k in models} and m["bytes"] == sum(m["files"].values())
    with safe_open(str(tmp_path / "bundle" / "videoworld.safetensors"), "pt") as f:
        assert json.loads(f.metadata()["tokens"])["tokenizer"] == "tokenizer.safetensors"
        assert all(f.get_tensor(k).dtype in (torch.float16, torch.int64) for k in f.keys())
    monkeypatch.chdir(tmp_path)
    path, kw = pretrained_player("videoworld", {"retries": 0}, folder=tmp_path / "bundle")
    assert kw == {"reader": "board", "retries": 0}
    b = Board(9)
    b.play(40)
    p = NeuralPlayer(path, seed=0, **kw)
    m = p.genmove(b, 2)
    assert m == PASS or b.is_legal(m, 2)
    a, e = Generator.load(runs["state"]), Generator.load(tmp_path / "bundle" / "state.safetensors")
    prompt = a.prompt(*play_context("state", a.context, None, None, history_states(b), [40], 81))
    assert torch.allclose(a.model(prompt[None]), e.model(prompt[None]), atol=2e-2)
    with pytest.raises(ValueError, match="no pretrained"):
        pretrained_player("codes-only", {}, folder=tmp_path / "bundle")


def test_a_player_draws_its_context_clips_and_imagination_as_its_ldm_does(runs, tmp_path):
    """With an LDM of perspective "mover" a player encodes each context clip drawn with its first mover white, and
    decodes its imagined step from the current frame drawn so (black to move: the colours exchanged); the boards
    it hands back are in the colours as played."""
    from dataclasses import replace

    import numpy as np

    from videoworld.agent.players import history_states, register
    from videoworld.data.clips import frames_to_tensor, swap_colours
    from videoworld.go.players import make_player
    from videoworld.go.render import render_boards
    from videoworld.models.checkpoint import load_model

    register()
    ldm = load_model(runs["videoworld"].parent / "ldm.safetensors")[0]
    save_model_file(tmp_path / "mover.safetensors", "ldm", replace(ldm.cfg, perspective="mover"), ldm.state_dict())
    p = make_player(f"videoworld:{runs['videoworld']}@ldm={tmp_path / 'mover.safetensors'}@retries=1", seed=1)
    b = Board(9)
    for mv in (40, 41, 30, 31):
        b.play(mv)
    assert b.to_play == 1 and p.gen.context == 3
    seen = []
    encode = p.ldm.encode
    p.ldm.encode = lambda clip: seen.append(clip.clone()) or encode(clip)
    p._context(b, b.to_play)
    (clips,) = seen  # the two steps before the current frame, each clip cut at the current frame
    hs = history_states(b)[-3:]  # x_{t-2}, x_{t-1}, x_t
    size = p.ldm.cfg.image_size
    for i, mover in enumerate((1, 2)):  # x_{t-2}: black to move, x_{t-1}: white to move
        steps = np.minimum(i + np.arange(p.ldm.cfg.horizon + 1), 2)
        drawn = swap_colours(hs[steps]) if mover == 1 else hs[steps]
        assert torch.equal(clips[i], frames_to_tensor(render_boards(drawn, size)))
    im = p.imagination(b, b.to_play)
    assert np.array_equal(im["frames"][0], render_boards(swap_colours(b.array())[None], size)[0])
    assert all(set(x.ravel().tolist()) <= {0, 1, 2} for x in im["boards"])


def test_the_ldm_reader_plays_the_stone_its_first_code_decodes_to(runs):
    """``reader=ldm`` samples the codes alone (the first H tokens of a full sample, the same draws) and reads each
    sample's move as the one stone the LDM draws when it decodes code 1 from the current frame; a model without
    latent codes is refused."""
    import numpy as np

    from videoworld.agent.players import register
    from videoworld.data.clips import frames_to_tensor
    from videoworld.eval.frames import boards_from_frames, new_stone
    from videoworld.go.players import make_player
    from videoworld.go.render import render_boards

    register()
    p = make_player(f"videoworld:{runs['videoworld']}@reader=ldm@retries=2", seed=1)
    b = Board(9)
    for mv in (40, 41, 30):
        b.play(mv)
    prompt, side = p._prompt(b, b.to_play)
    draw = lambda codes_only, k=0: p.gen.sample([prompt] * 6, 9, generator=torch.Generator().manual_seed(3),  # noqa: E731
                                               codes_only=codes_only, perspective=side, first_codes=k)
    short, full, first = draw(True), draw(False), draw(True, 1)
    assert short["boards"] is None and np.array_equal(short["codes"], full["codes"])
    assert first["codes"].shape == (6, 1) and np.array_equal(first["codes"], full["codes"][:, :1])  # what it reads
    cur = frames_to_tensor(render_boards(b.array()[None], p.ldm.cfg.image_size))
    x = p.ldm.decode(cur.expand(6, -1, -1, -1), torch.from_numpy(short["codes"][:, :1]))
    read = boards_from_frames(x.float(), 9)[:, 0]
    want = new_stone(np.broadcast_to(b.array(), read.shape), read)
    got = [m for m, _ in p._read_ldm(b, b.to_play, short["codes"], side)]
    assert got == [None if w < 0 else (PASS if w == 81 else int(w)) for w in want]
    m = p.genmove(b, b.to_play)
    assert m == PASS or b.is_legal(m)
    with pytest.raises(ValueError, match="reader=ldm"):
        make_player(f"video:{runs['video']}@reader=ldm")


def test_vote_takes_the_most_read_legal_move():
    """The vote: the most frequent reading, ties to the larger summed score then the first drawn; passes count
    only when accepted or when every reading is one."""
    import numpy as np

    from videoworld.agent.players import vote

    sc = np.zeros(82)
    sc[31] = 0.6
    assert vote([(30, sc), (31, sc), (30, sc)]) == 30
    assert vote([(30, sc), (31, sc)]) == 31  # a tie: 31 scored higher
    assert vote([(30, sc), (29, sc)]) == 30  # a tie at equal scores: the first drawn
    assert vote([(PASS, sc), (PASS, sc), (30, sc)]) == 30
    assert vote([(PASS, sc), (PASS, sc), (30, sc)], accept_pass=True) == PASS
    assert vote([(PASS, sc)]) == PASS and vote([]) is None


@pytest.mark.parametrize("layout", ["state", "videoworld"])
def test_a_voting_player_plays_the_mode_of_its_own_batch_of_samples(runs, layout):
    """``votes=N`` draws N samples in one batch with the player's generator and plays the legal move most of
    them read; ``votes=1`` is the one-sample player."""
    from videoworld.agent.players import register, to_move, vote
    from videoworld.go.players import make_player

    register()
    b = Board(9)
    for mv in (40, 41, 30):
        b.play(mv)
    colour, reader = b.to_play, "" if layout == "state" else "@reader=stone"
    p = make_player(f"{layout}:{runs[layout]}@votes=8@retries=0@passes=accept{reader}", seed=3)
    frames, codes = p._context(b, colour)
    prompt = p.gen.prompt(frames, codes, to_move(b, colour))
    out = p.gen.sample([prompt] * 8, 9, generator=torch.Generator().manual_seed(3), codes_only=layout == "state")
    readings = p._read(b, colour, out, 81)
    assert len(readings) == 8
    legal = [(m, sc) for m, sc in readings if m is not None and (m == PASS or b.is_legal(m, colour))]
    expected = vote(legal, accept_pass=True)
    move = p.genmove(b, colour)
    assert move == expected if expected is not None else p.last_fallback
    one = make_player(f"{layout}:{runs[layout]}@retries=0@passes=accept{reader}", seed=3)
    same = make_player(f"{layout}:{runs[layout]}@votes=1@retries=0@passes=accept{reader}", seed=3)
    assert [one.genmove(b, colour) for _ in range(3)] == [same.genmove(b, colour) for _ in range(3)]
    with pytest.raises(ValueError, match="votes must be"):
        make_player(f"{layout}:{runs[layout]}@votes=0")


@pytest.mark.parametrize("layout", ["state", "videoworld"])
def test_read_samples_draws_what_a_voting_genmove_votes_on(runs, layout):
    """``read_samples`` draws and reads as ``genmove`` does: a voting player with the same seed plays one of the
    legal moves its samples read most often."""
    from collections import Counter

    from videoworld.agent.players import register
    from videoworld.go.players import make_player

    register()
    b = Board(9)
    for mv in (40, 41, 30, 31):
        b.play(mv)
    colour, reader = b.to_play, "" if layout == "state" else "@reader=stone"
    spec = f"{layout}:{runs[layout]}@votes=6@retries=0@passes=accept{reader}"
    moves = make_player(spec, seed=5).read_samples(b, colour, 6)
    assert len(moves) == 6 and all(m is None or m == PASS or 0 <= m < 81 for m in moves)
    counts = Counter(m for m in moves if m is not None and (m == PASS or b.is_legal(m, colour)))
    voter = make_player(spec, seed=5)
    move = voter.genmove(b, colour)
    if counts:
        assert counts[move] == max(counts.values())
    else:
        assert voter.last_fallback


def test_the_idm_reads_a_batch_as_it_reads_each_sample(runs, tmp_path):
    """The IDM reader's batched reading of N samples equals reading each sample alone."""
    import numpy as np

    from videoworld.agent.players import register, to_move
    from videoworld.go.players import make_player
    from videoworld.models.idm import IDMConfig, InverseDynamicsModel

    register()
    torch.manual_seed(0)
    cfg = IDMConfig(image_size=16, pool=8, horizon=3, hidden=32, layers=2)
    save_model_file(tmp_path / "idm.safetensors", "idm", cfg, InverseDynamicsModel(cfg).state_dict())
    p = make_player(f"videoworld:{runs['videoworld']}@reader=idm@idm={tmp_path / 'idm.safetensors'}", seed=0)
    b = Board(9)
    b.play(40)
    frames, codes = p._context(b, b.to_play)
    prompt = p.gen.prompt(frames, codes, to_move(b, b.to_play))
    out = p.gen.sample([prompt] * 4, 9, generator=torch.Generator().manual_seed(0))
    batch = p._read(b, b.to_play, out, 81)
    for i, (m, sc) in enumerate(batch):
        row = {k: (v[i : i + 1] if v is not None else None) for k, v in out.items()}
        (m1, sc1), = p._read(b, b.to_play, row, 81)
        assert m == m1 and np.allclose(sc, sc1, atol=1e-5)
