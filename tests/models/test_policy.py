"""The reference policy: board planes, symmetries that move stones and moves alike, training, the player."""

import numpy as np
import pytest
import torch

from videoworld.go.board import BLACK, WHITE, Board
from videoworld.go.coords import board_from_ascii, from_gtp
from videoworld.models.policy import PRESETS, PolicyNet, apply_symmetry, board_planes, symmetry_index

CORNER = """
X O . . . . . . .
. . . . . . . . .
. . . . . . . . .
. . . . . . . . .
. . . . . . . . .
. . . . . . . . .
. . . . . . . . .
. . . . . . . . .
. . . . . . . . .
"""


def test_planes_are_seen_from_the_side_to_move():
    b = torch.from_numpy(board_from_ascii(CORNER).array().astype(np.int64))[None].repeat(2, 1, 1)
    planes = board_planes(b, torch.tensor([BLACK, WHITE]))
    assert planes.shape == (2, 4, 9, 9)
    assert planes[0, 0, 0, 0] == 1 and planes[0, 1, 0, 1] == 1  # black to move: A9 own, B9 other
    assert planes[1, 0, 0, 1] == 1 and planes[1, 1, 0, 0] == 1  # white to move: the other way round
    assert planes[:, 2].sum() == 2 * 79 and planes[:, 3].sum() == 2 * 81


@pytest.mark.parametrize("k", range(8))
def test_a_symmetry_moves_the_move_with_the_stones(k):
    """Play the move, then transform; or transform, then play the transformed move: the same board."""
    rng = np.random.default_rng(k)
    boards = torch.from_numpy(rng.integers(0, 3, (5, 9, 9)))
    moves = torch.from_numpy(rng.integers(0, 81, 5))
    moves[0] = 81  # a pass stays a pass
    played = boards.clone().reshape(5, -1)
    played[torch.arange(1, 5), moves[1:]] = 3
    after, _ = apply_symmetry(played.reshape(5, 9, 9), moves, k)
    sym, sym_moves = apply_symmetry(boards, moves, k)
    flat = sym.clone().reshape(5, -1)
    flat[torch.arange(1, 5), sym_moves[1:]] = 3
    assert torch.equal(flat.reshape(5, 9, 9), after) and int(sym_moves[0]) == 81
    assert sorted(symmetry_index(9, k).tolist()) == list(range(82))


def test_the_network_gives_one_logit_per_move_and_batch_rows_are_independent():
    torch.manual_seed(0)
    net = PolicyNet(PRESETS["tiny"]).eval()
    x = board_planes(torch.randint(0, 3, (3, 9, 9)), torch.tensor([1, 2, 1]))
    out = net(x)
    assert out.shape == (3, 82)
    torch.testing.assert_close(net(x[1:2]), out[1:2], rtol=1e-5, atol=1e-5)  # eval mode: no batch statistics


def test_the_reference_learns_the_moves_of_its_games(tmp_path):
    """One game's 60 positions, each with its one move: memorised, the loss falls far below uniform (ln 82 = 4.41)."""
    from conftest import random_records
    from videoworld.data.store import write_shard
    from videoworld.train.recipes import get_recipe, run

    store = tmp_path / "g"
    write_shard(store / "a", random_records(1, seed=3, max_moves=60) * 4)
    recipe = get_recipe("policy", "tiny", steps=80, eval_every=0, ckpt_every=40, batch_size=32, lr=5e-3)
    s = run("policy", recipe, str(store), str(tmp_path / "run"), val_data=str(store), progress=False)
    assert s["steps"] == 80 and s["val_loss"] < 3.5
    cfg = (tmp_path / "run" / "config.json").read_text()
    assert '"machine"' in cfg and '"cpu_kind"' in cfg  # the machine and its speed choices are recorded


def test_the_player_plays_legal_moves_and_counts_first_draws(tmp_path):
    from videoworld.go.players import make_player
    from videoworld.models.checkpoint import save_model_file

    torch.manual_seed(0)
    net = PolicyNet(PRESETS["tiny"])
    save_model_file(tmp_path / "p.safetensors", "policy", net.cfg, net.state_dict())
    p = make_player(f"policy:{tmp_path / 'p.safetensors'}@retries=50", seed=1)
    board = Board(9)
    for _ in range(30):
        m = p.genmove(board, board.to_play)
        assert m == -1 or board.is_legal(m)
        board.play(m)
    assert p.stats["moves"] == 30 and 0 < p.stats["first_legal"] <= 30
    greedy = make_player(f"policy:{tmp_path / 'p.safetensors'}@temperature=0", seed=1)
    b = Board(9)
    probs = greedy.probabilities([b], [BLACK])[0]
    assert greedy.genmove(b, BLACK) == (-1 if probs.argmax() == 81 else int(probs.argmax()))  # temperature 0: argmax
    occupied = board_from_ascii(CORNER)
    assert greedy.genmove(occupied, BLACK) not in (from_gtp("A9", 9), from_gtp("B9", 9))


def test_a_policy_run_has_a_learning_curve_against_minutes(tmp_path):
    from pathlib import Path

    from conftest import random_records
    from videoworld.data.store import write_shard
    from videoworld.eval.curve import learning_curve, run_player_kind, training_minutes
    from videoworld.train.recipes import get_recipe, run

    write_shard(tmp_path / "g" / "a", random_records(3, seed=4, max_moves=30))
    recipe = get_recipe("policy", "tiny", steps=20, eval_every=0, ckpt_every=10, log_every=5, batch_size=16)
    run("policy", recipe, str(tmp_path / "g"), str(tmp_path / "run"), progress=False)
    assert run_player_kind(tmp_path / "run") == "policy"
    minutes = training_minutes(tmp_path / "run")
    assert sorted(minutes) == [5, 10, 15, 20] and all(a < b for a, b in zip(list(minutes.values()), list(minutes.values())[1:]))
    testset = Path(__file__).resolve().parents[2] / "data" / "gobench-cpu" / "testset"
    rows = learning_curve(tmp_path / "run", "policy", testset, limit=3)
    assert [r["step"] for r in rows] == [10, 20] and rows[1]["minutes"] == round(minutes[20], 3)
    assert rows[0]["tokens"] == 10 * 16 and rows[0]["positions"] == 3


def _policy_and_empty_bundle(tmp_path):
    """A tiny policy model file and an empty bundle folder beside it."""
    from tests_support import empty_bundle

    from videoworld.models.checkpoint import save_model_file

    torch.manual_seed(0)
    net = PolicyNet(PRESETS["tiny"])
    save_model_file(tmp_path / "p.safetensors", "policy", net.cfg, net.state_dict())
    return tmp_path / "p.safetensors", empty_bundle(tmp_path / "bundle")


def test_a_policy_run_joins_a_bundle_as_a_pretrained_agent(tmp_path):
    from videoworld.agent.pretrained import add_agent, pretrained_player
    from videoworld.go.players import make_player

    _, bundle = _policy_and_empty_bundle(tmp_path)
    m = add_agent("policy", tmp_path / "p.safetensors", {"retries": 3}, bundle)
    assert m["files"]["policy.safetensors"] == (bundle / "policy.safetensors").stat().st_size == m["bytes"]
    path, kw = pretrained_player("policy", {}, folder=bundle)
    assert kw == {"retries": 3}
    p = make_player(f"policy:{path}", seed=0)
    torch.testing.assert_close(torch.from_numpy(p.probabilities([Board(9)], [BLACK])),  # float16 weights, same net
                               torch.from_numpy(make_player(f"policy:{tmp_path / 'p.safetensors'}").probabilities(
                                   [Board(9)], [BLACK])), rtol=0.02, atol=0.002)


def test_pretrained_add_replaces_an_agent_and_keeps_its_options(tmp_path):
    """``videoworld pretrained --add KIND=RUN``: a new agent redraws 3 times; a replaced one keeps its options."""
    import json

    from videoworld.cli import main

    model, bundle = _policy_and_empty_bundle(tmp_path)
    add = ["pretrained", "--out", str(bundle), "--add", f"policy={model}", "--json"]
    assert main(add) == 0
    m = json.loads((bundle / "bundle.json").read_text())
    assert m["agents"]["policy"]["options"] == {"retries": 3}
    m["agents"]["policy"]["options"] = {"retries": 5, "temperature": 0.5}
    (bundle / "bundle.json").write_text(json.dumps(m))
    assert main(add) == 0
    assert json.loads((bundle / "bundle.json").read_text())["agents"]["policy"]["options"] == {"retries": 5,
                                                                                              "temperature": 0.5}


def test_pretrained_add_with_new_options_and_a_malformed_with(tmp_path):
    """``--options @k=v...`` replaces the kept options (typed as a player spec types them); ``--with`` wants STEM=RUN."""
    import json

    from videoworld.cli import main

    model, bundle = _policy_and_empty_bundle(tmp_path)
    assert main(["pretrained", "--out", str(bundle), "--add", f"policy={model}", "--options", "@retries=5@temperature=0.5",
                 "--json"]) == 0
    assert json.loads((bundle / "bundle.json").read_text())["agents"]["policy"]["options"] == {"retries": 5,
                                                                                              "temperature": 0.5}
    assert main(["pretrained", "--out", str(bundle), "--add", f"policy={model}", "--with", "tokenizer"]) == 2


def test_a_bundle_file_stored_as_int8_rows_is_half_the_bytes_and_plays_the_same_net(tmp_path):
    """``videoworld pretrained --int8 STEM``: the file rewritten in place, the manifest's sizes with it."""
    import json

    from tests_support import empty_bundle

    from videoworld.cli import main
    from videoworld.go.players import make_player
    from videoworld.models.checkpoint import save_model_file

    torch.manual_seed(0)
    net = PolicyNet(PRESETS["cpu"])  # 64-channel convolutions: large enough to be stored as int8
    save_model_file(tmp_path / "p.safetensors", "policy", net.cfg, net.state_dict())
    bundle = empty_bundle(tmp_path / "bundle")
    assert main(["pretrained", "--out", str(bundle), "--add", f"policy={tmp_path / 'p.safetensors'}"]) == 0
    half = (bundle / "policy.safetensors").stat().st_size
    before = make_player(f"policy:{bundle / 'policy.safetensors'}").probabilities([Board(9)], [BLACK])
    assert main(["pretrained", "--out", str(bundle), "--int8", "policy", "--json"]) == 0
    m = json.loads((bundle / "bundle.json").read_text())
    assert m["files"]["policy.safetensors"] == (bundle / "policy.safetensors").stat().st_size == m["bytes"] < 0.55 * half
    after = make_player(f"policy:{bundle / 'policy.safetensors'}").probabilities([Board(9)], [BLACK])
    torch.testing.assert_close(torch.from_numpy(after), torch.from_numpy(before), rtol=0.05, atol=0.002)
    assert main(["pretrained", "--out", str(bundle), "--int8", "policy"]) == 0  # again: the same bytes
    assert (bundle / "policy.safetensors").stat().st_size == m["bytes"]
    assert main(["pretrained", "--out", str(bundle), "--int8", "video"]) == 2  # not in the bundle: a clear error
