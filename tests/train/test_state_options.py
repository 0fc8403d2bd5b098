"""The state layout's options (``point_head``, ``whole_frames``, ``symmetries``, ``relative``) are checked against the data and
the loss before training, and a run with all of them trains, saves and loads; so does a video run over a points
tokenizer's frames (``--vocab cells``), which then plays."""

from dataclasses import replace

import pytest
import torch

from videoworld.agent.generator import Generator
from videoworld.data.store import write_shard
from videoworld.data.tokens import tokenize
from videoworld.errors import UserError
from videoworld.go.match import play_game
from videoworld.go.players import RandomPlayer
from videoworld.models.checkpoint import load_model
from videoworld.models.tokenizer import FrameTokenizer, TokenizerConfig
from videoworld.models.transformer import PRESETS
from videoworld.train.recipes import get_recipe, run


@pytest.fixture(scope="module")
def tokens(tmp_path_factory):
    root = tmp_path_factory.mktemp("state-options")
    recs = [play_game(RandomPlayer(2 * k), RandomPlayer(2 * k + 1), size=5, max_moves=20, seed=k) for k in range(6)]
    write_shard(root / "games" / "g", recs)
    torch.manual_seed(0)
    tok = FrameTokenizer(TokenizerConfig(image_size=16, grid=4, width=8, channel_mult=(1, 2)))
    tokenize(tok, None, root / "games", root / "tokens", progress=False)
    return root / "tokens"


def _recipe(model, **data):
    r = get_recipe("transformer", "tiny", data={"layout": "state", "context": 2, **data}, steps=6, batch_size=8,
                   eval_every=6, ckpt_every=6, bf16=False)
    return replace(r, model=model)


TINY = replace(PRESETS["tiny"], n_layer=1, dim=32, n_head=2)


@pytest.mark.parametrize("model, data, message", [
    (replace(TINY, point_head=5, whole_frames=True), {"loss_balance": "tokens"}, "whole_frames"),
    (replace(TINY, point_head=9), {"loss_balance": "codes"}, "point_head 9 needs the cell tokens of a 9x9 board"),
    (TINY, {"layout": "video", "symmetries": True}, "symmetries"),
    (TINY, {"layout": "video", "relative": True}, "no colour-swapped twin"),  # relative video: tokenize --colours both
])
def test_options_that_do_not_fit_are_refused(tokens, tmp_path, model, data, message):
    with pytest.raises(UserError, match=message):
        run("transformer", _recipe(model, **data), tokens, tmp_path / "run", progress=False)


def test_a_run_with_every_option_trains_saves_and_loads(tokens, tmp_path):
    model = replace(TINY, board_bias=5, point_head=5, whole_frames=True)
    run("transformer", _recipe(model, loss_balance="codes", symmetries=True, relative=True), tokens, tmp_path / "run",
        progress=False)
    m, _ = load_model(tmp_path / "run", kind="transformer")
    assert m.cfg.whole_frames and m.cfg.point_head == 5 and m.cfg.frame_ids == 3 * 25 + 1
    assert Generator.load(tmp_path / "run").vocab.relative


@pytest.fixture(scope="module")
def points_tokens(tmp_path_factory):
    """Tokens of a tokenizer with a token on every intersection of a 9x9 board, and a tiny LDM's codes."""
    from tests_support import random_store

    from videoworld.models.checkpoint import save_model_file
    from videoworld.models.ldm import LatentDynamicsModel, LDMConfig

    root = tmp_path_factory.mktemp("cells")
    torch.manual_seed(0)
    tcfg = TokenizerConfig(image_size=36, grid=9, width=4, channel_mult=(1, 2), levels=(3, 3))  # 9 codes a cell
    lcfg = LDMConfig(image_size=16, horizon=3, width=8, channel_mult=(1, 2), dim=32, heads=2, depth=1)
    save_model_file(root / "tok.safetensors", "tokenizer", tcfg, FrameTokenizer(tcfg).state_dict())
    save_model_file(root / "ldm.safetensors", "ldm", lcfg, LatentDynamicsModel(lcfg).state_dict())
    tokenize(load_model(root / "tok.safetensors")[0], load_model(root / "ldm.safetensors")[0],
             random_store(root / "games"), root / "tokens", progress=False,
             sources={"tokenizer": str(root / "tok.safetensors"), "ldm": str(root / "ldm.safetensors")})
    return root / "tokens"


def test_a_cells_run_reads_frames_as_cells_and_plays(points_tokens, tokens, tmp_path):
    from videoworld.go.board import PASS, Board
    from videoworld.go.players import make_player
    from videoworld.agent.players import register

    model = replace(TINY, board_bias=9, cell_embed=9, local_bias=1.0)
    r = _recipe(model, layout="videoworld", vocab="cells", loss_balance="parts")
    run("transformer", r, points_tokens, tmp_path / "run", progress=False)
    m, _ = load_model(tmp_path / "run", kind="transformer")
    assert m.cfg.board_bias == 9 and not m.cfg.board_moves  # the ids after the cells are latent codes
    assert m.cfg.cell_values == 9 and Generator.load(tmp_path / "run").vocab.cell_values == 9
    register()
    p = make_player(f"videoworld:{tmp_path / 'run'}@reader=board@retries=2", seed=1)
    b = Board(9)
    b.play(40)
    mv = p.genmove(b, b.to_play)
    assert mv == PASS or b.is_legal(mv)
    # shipped with its own tokenizer and LDM (``pretrained --add videoworld=RUN --with tokenizer-points=...``)
    from tests_support import empty_bundle

    from videoworld.agent.pretrained import add_agent, pretrained_player

    bundle = empty_bundle(tmp_path / "bundle")
    root = points_tokens.parent
    m = add_agent("videoworld", tmp_path / "run", {"reader": "board", "retries": 2}, bundle,
                  files={"tokenizer-points": root / "tok.safetensors", "ldm": root / "ldm.safetensors"})
    assert set(m["files"]) == {"tokenizer-points.safetensors", "ldm.safetensors", "videoworld.safetensors"}
    path, kw = pretrained_player("videoworld", {}, folder=bundle)
    mv = make_player(f"videoworld:{path}@reader={kw['reader']}@retries=2", seed=1).genmove(b, b.to_play)
    assert mv == PASS or b.is_legal(mv)
    with pytest.raises(UserError, match="point_head 9 needs the cell tokens"):  # no moves follow the frames here
        run("transformer", _recipe(replace(model, point_head=9), layout="videoworld", vocab="cells"), points_tokens,
            tmp_path / "bad", progress=False)
    with pytest.raises(UserError, match="a token on every intersection"):  # 16 tokens a frame: no cells
        run("transformer", _recipe(TINY, layout="video", vocab="cells"), tokens, tmp_path / "bad2", progress=False)


def test_a_code_pointer_run_keeps_the_table_of_its_training_games_and_plays(points_tokens, tokens, tmp_path):
    """``code_pointer``: the slot table counted from the training games (frames and codes only) travels in the
    checkpoint and scores the player's first code; frames of another token count, or the state layout, are refused."""
    import numpy as np

    from videoworld.data.tokens import TokenStore
    from videoworld.go.board import PASS, Board
    from videoworld.go.players import make_player
    from videoworld.agent.players import register
    from videoworld.models.code_pointer import code_slot_table
    from videoworld.train.tasks import split_games

    model = replace(TINY, board_bias=9, cell_embed=9, local_bias=1.0, code_pointer=81)
    run("transformer", _recipe(model, layout="videoworld", vocab="cells", loss_balance="parts"), points_tokens,
        tmp_path / "run", progress=False)
    m, _ = load_model(tmp_path / "run", kind="transformer")
    store, vocab = TokenStore(points_tokens), Generator.load(tmp_path / "run").vocab
    train = split_games(store, get_recipe("transformer", "tiny").data.val_fraction)[0]
    want = code_slot_table([store.game(g) for g in train], vocab, 81)
    assert want.sum() > 0 and np.allclose(want.sum(1)[want.sum(1) > 0], 1)
    np.testing.assert_array_equal(m.code_pointer.table.numpy(), want)
    assert m.cfg.code_ids == vocab.code_range and m.cfg.act_id == vocab.special("<act>")
    from videoworld.train.tasks import TransformerTask  # the sharper table (code_min_rate) from the same games

    r = _recipe(replace(model, code_min_rate=0.9), layout="videoworld", vocab="cells")
    sharp = TransformerTask(r.model, str(points_tokens), dcfg=r.data).build_model().code_pointer.table.numpy()
    np.testing.assert_array_equal(sharp, code_slot_table([store.game(g) for g in train], vocab, 81, 0.9))
    assert not np.array_equal(sharp, want)
    register()
    b = Board(9)
    b.play(40)
    mv = make_player(f"videoworld:{tmp_path / 'run'}@reader=board@retries=2", seed=1).genmove(b, b.to_play)
    assert mv == PASS or b.is_legal(mv)
    with pytest.raises(UserError, match="code_pointer 16 reads the latent codes after frames of 16 tokens"):
        run("transformer", _recipe(replace(model, code_pointer=16), layout="videoworld", vocab="cells"), points_tokens,
            tmp_path / "bad", progress=False)
    with pytest.raises(UserError, match="code_pointer 16"):  # the state layout's move is one token: point_head
        run("transformer", _recipe(replace(TINY, code_pointer=16)), tokens, tmp_path / "bad2", progress=False)


def test_a_slot_loss_run_keeps_the_ranges_of_its_vocabulary_and_plays(points_tokens, tokens, tmp_path):
    """``slot_loss``: the ranges the loss normalises over are set from the run's vocabulary, travel in the checkpoint
    and are the ones the player's slots draw from."""
    from videoworld.go.board import PASS, Board
    from videoworld.go.players import make_player
    from videoworld.agent.players import register

    model = replace(TINY, board_bias=9, cell_embed=9, local_bias=1.0, code_pointer=81, slot_loss=True)
    run("transformer", _recipe(model, layout="videoworld", vocab="cells"), points_tokens, tmp_path / "run",
        progress=False)
    m, _ = load_model(tmp_path / "run", kind="transformer")
    gen = Generator.load(tmp_path / "run")
    assert m.cfg.slot_loss and m.cfg.slot_starts == gen.vocab.slot_starts()
    bounds = list(m.cfg.slot_starts) + [m.cfg.vocab_size]
    ranges = set(zip(bounds[:-1], bounds[1:]))
    assert {(s.lo, s.hi) for s in gen.template(81) if s.forced is None} <= ranges  # train as the sampler plays
    register()
    b = Board(9)
    b.play(40)
    mv = make_player(f"videoworld:{tmp_path / 'run'}@reader=board@retries=2", seed=1).genmove(b, b.to_play)
    assert mv == PASS or b.is_legal(mv)
    run("transformer", _recipe(replace(TINY, slot_loss=True)), tokens, tmp_path / "state", progress=False)  # moves
    s, _ = load_model(tmp_path / "state", kind="transformer")
    assert s.cfg.slot_starts == Generator.load(tmp_path / "state").vocab.slot_starts()


def test_a_cells_run_reading_its_frames_whole_trains_on_the_codes_and_plays_by_its_ldm(points_tokens, tmp_path):
    """The preset ``cpu-local-frames-pointer-whole-slots`` at tiny size: cell frames read whole, the loss on the
    codes alone (``loss_balance`` codes, set by the preset), the code pointer and ``slot_loss``; it trains, saves,
    loads, and its player reads the move from code 1 with the LDM (``reader=ldm``)."""
    from videoworld.agent.players import register
    from videoworld.go.board import PASS, Board
    from videoworld.go.players import make_player

    preset = get_recipe("transformer", "cpu-local-frames-pointer-whole-slots")
    assert preset.data.loss_balance == "codes" and preset.model.whole_frames
    model = replace(TINY, board_bias=9, cell_embed=9, local_bias=1.0, code_pointer=81, slot_loss=True, whole_frames=True)
    run("transformer", _recipe(model, layout="videoworld", vocab="cells", loss_balance="codes"), points_tokens,
        tmp_path / "run", progress=False)
    m, _ = load_model(tmp_path / "run", kind="transformer")
    assert m.cfg.whole_frames and m.cfg.code_pointer == 81 and m.cfg.slot_loss
    register()
    b = Board(9)
    b.play(40)
    mv = make_player(f"videoworld:{tmp_path / 'run'}@reader=ldm@retries=2", seed=1).genmove(b, b.to_play)
    assert mv == PASS or b.is_legal(mv)
