import pytest
import torch

from videoworld.data.tokens import tokenize
from videoworld.go.board import PASS, Board
from videoworld.models.ldm import LatentDynamicsModel, LDMConfig
from videoworld.models.tokenizer import FrameTokenizer, TokenizerConfig
from videoworld.train.checkpoint import save_model_file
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
    from videoworld.train.checkpoint import load_model

    tok, ldm = load_model(tmp / "tok.safetensors")[0], load_model(tmp / "ldm.safetensors")[0]
    tokenize(tok, ldm, store, tmp / "tokens", sources={"tokenizer": str(tmp / "tok.safetensors"),
                                                       "ldm": str(tmp / "ldm.safetensors")}, progress=False)
    out = {}
    for layout in ("videoworld", "video", "state", "videoworld-digits"):
        kind, _, vocab = layout.partition("-")
        r = get_recipe("transformer", "tiny", data={"layout": kind, "context": 3, "vocab": vocab or None}, steps=3,
                       batch_size=4, eval_every=0)
        run("transformer", r, tmp / "tokens", tmp / layout, progress=False)
        out[layout] = tmp / layout
    return out


@pytest.mark.parametrize("layout", ["videoworld", "video", "state", "videoworld-digits"])
def test_neural_players_return_legal_moves_and_count_resamples(runs, layout):
    from videoworld.agent.players import register
    from videoworld.go.players import make_player

    register()
    run_dir, layout = runs[layout], layout.split("-")[0]
    p = make_player(f"{layout}:{run_dir}@retries=2@temperature=1.0", seed=1)
    b = Board(9)
    for mv in (40, 41, 30):
        b.play(mv)
    for reader in ("board", "pixels"):
        p.reader = reader
        m = p.genmove(b, b.to_play)
        assert m == PASS or b.is_legal(m)
    assert p.stats["moves"] == 2 and 0 <= p.stats["resamples"] <= 2 * 2
    with pytest.raises(ValueError, match="asked for"):
        make_player(f"{'state' if layout != 'state' else 'video'}:{run_dir}")
    with pytest.raises(ValueError, match="unknown neural player option"):
        make_player(f"{layout}:{run_dir}@colour=3")


@pytest.mark.parametrize("layout", ["videoworld", "video"])
def test_imagined_boards(runs, layout):
    """``imagine``: H boards decoded from one sampled step's codes (videoworld), else the one generated board."""
    from videoworld.agent.players import register
    from videoworld.go.play import TerminalGame
    from videoworld.go.players import make_player

    register()
    p = make_player(f"{layout}:{runs[layout]}", seed=1)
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
