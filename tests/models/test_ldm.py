import pytest
import torch

from videoworld.models.ldm import LatentDynamicsModel, LDMConfig

CFG = LDMConfig(image_size=16, horizon=4, width=8, channel_mult=(1, 2), dim=32, heads=2, depth=1)


def _clip(b=2, cfg=CFG, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.rand(b, cfg.horizon + 1, 3, cfg.image_size, cfg.image_size, generator=g) * 2 - 1


def test_shapes():
    torch.manual_seed(0)
    m = LatentDynamicsModel(CFG)
    x = _clip()
    recon, idx, loss = m(x)
    assert recon.shape == (2, CFG.horizon, 3, 16, 16)
    assert idx.shape == (2, CFG.horizon) and idx.dtype == torch.int64
    assert 0 <= idx.min() and idx.max() < m.codebook_size == 64_000
    assert loss.ndim == 0 and loss.requires_grad


@pytest.mark.parametrize("residual,value_position,code_scale",
                         [(True, False, "batch"), (False, False, "batch"), (True, True, "batch"), (True, True, "batch+clip")])
@pytest.mark.parametrize("change_pool", [False, True])
def test_code_h_sees_only_frames_up_to_h_plus_1(residual, value_position, code_scale, change_pool):
    torch.manual_seed(1)
    m = LatentDynamicsModel(LDMConfig(**{**CFG.__dict__, "residual": residual, "value_position": value_position,
                                         "code_scale": code_scale, "change_pool": change_pool}))
    x = _clip(seed=1)
    feats = m.features(x)
    z = m.queries(feats)  # continuous codes: a stricter check than the rounded indices
    for h in range(CFG.horizon):
        x2 = x.clone()
        x2[:, h + 2 :] = torch.rand_like(x2[:, h + 2 :])  # change every frame after t+h+1
        z2 = m.queries(m.features(x2))
        assert torch.allclose(z2[:, : h + 1], z[:, : h + 1], atol=1e-6), h
        if h + 2 <= CFG.horizon:
            assert not torch.allclose(z2[:, h + 1 :], z[:, h + 1 :]), "later codes should see the change"


@pytest.mark.parametrize("change_input", [False, True])
def test_encoder_features_are_causal_in_time(change_input):
    torch.manual_seed(2)
    m = LatentDynamicsModel(LDMConfig(**{**CFG.__dict__, "change_input": change_input}))
    x = _clip(seed=2)
    f = m.features(x)
    x2 = x.clone()
    x2[:, 3:] = 0
    f2 = m.features(x2)
    assert torch.allclose(f[:, :, :3], f2[:, :, :3], atol=1e-6)
    assert not torch.allclose(f[:, :, 3:], f2[:, :, 3:])


def test_decoder_target_h_uses_codes_up_to_h_only():
    torch.manual_seed(3)
    m = LatentDynamicsModel(CFG)
    with torch.no_grad():  # the code paths start at zero; give them weights so codes matter
        for p in m.decoder.parameters():
            p.add_(torch.randn_like(p) * 0.05)
    x = _clip(seed=3)
    codes = m.encode(x)
    out = m.decode(x[:, 0], codes)
    codes2 = codes.clone()
    codes2[:, 2:] = (codes2[:, 2:] + 977) % m.codebook_size
    out2 = m.decode(x[:, 0], codes2)
    assert torch.allclose(out[:, :2], out2[:, :2], atol=1e-6)
    assert not torch.allclose(out[:, 2:], out2[:, 2:])


def test_decode_of_encoded_codes_matches_forward_and_fsq_round_trip():
    torch.manual_seed(4)
    m = LatentDynamicsModel(CFG)
    x = _clip(seed=4)
    recon, idx, _ = m(x)
    assert torch.allclose(m.decode(x[:, 0], idx), recon, atol=1e-5)
    codes, idx2 = m.quantize(m.features(x))
    assert torch.equal(m.fsq.codes_to_indices(m.fsq.indices_to_codes(idx2)), idx2)
    assert torch.allclose(m.fsq.indices_to_codes(idx2), codes, atol=1e-6)
    # a shorter code prefix decodes the first frames identically
    assert torch.allclose(m.decode(x[:, 0], idx[:, :2]), recon[:, :2], atol=1e-5)


def test_overfits_a_handful_of_board_clips():
    from videoworld.data.clips import frames_to_tensor
    from videoworld.go.render import render_boards

    torch.manual_seed(0)
    boards = torch.zeros(4, CFG.horizon + 1, 9, 9, dtype=torch.int64)
    for b in range(4):  # a stone appears at each step
        for h in range(1, CFG.horizon + 1):
            boards[b, h:, (b * 2 + h) % 9, (b + 3 * h) % 9] = 1 + (h % 2)
    x = frames_to_tensor(render_boards(boards.view(-1, 9, 9).numpy(), 16)).view(4, CFG.horizon + 1, 3, 16, 16)
    m = LatentDynamicsModel(CFG)
    opt = torch.optim.AdamW(m.parameters(), lr=3e-3)
    losses = []
    for _ in range(80):
        _, _, loss = m(x)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.25 * losses[0]


def test_change_weighted_loss_is_mse_without_change_and_weighs_the_changed_pixels():
    from videoworld.models.ldm import reconstruction_loss

    clip = _clip(seed=3)
    recon = torch.rand_like(clip[:, 1:])
    assert torch.allclose(reconstruction_loss(recon, clip, 0.0), torch.nn.functional.mse_loss(recon, clip[:, 1:]))
    still = clip[:, :1].expand_as(clip).clone()  # nothing changes: every pixel weighs the same, plain MSE
    assert torch.allclose(reconstruction_loss(recon, still, 30.0), torch.nn.functional.mse_loss(recon, still[:, 1:]))
    moved = still.clone()
    moved[:, 1:, :, 2:4, 2:4] += 0.5  # a "stone": 4 pixels change in every later frame
    on_stone, off_stone = moved[:, 1:].clone(), moved[:, 1:].clone()
    on_stone[:, :, :, 2, 2] += 1.0  # the same error, once on a changed pixel, once on an unchanged one
    off_stone[:, :, :, 9, 9] += 1.0
    assert reconstruction_loss(on_stone, moved, 30.0) > 20 * reconstruction_loss(off_stone, moved, 30.0)
    assert torch.allclose(reconstruction_loss(on_stone, moved, 0.0), reconstruction_loss(off_stone, moved, 0.0))


def test_new_stone_names_the_move_between_two_boards():
    import numpy as np

    from videoworld.eval.frames import new_stone
    b = np.zeros((4, 4), int)  # . X O . / X O . . / empty rows (1 black, 2 white)
    b[0, 1], b[0, 2], b[1, 0], b[1, 1] = 1, 2, 1, 2
    a = b.copy()
    a[1, 2] = 1  # black plays (1, 2)
    capture = b.copy()
    capture[0, 0], capture[0, 1], capture[1, 0] = 2, 0, 0  # (0, 0) filled, two stones gone as by a capture
    two = a.copy()
    two[3, 3] = 2
    got = new_stone(np.stack([b, b, b, b]), np.stack([a, capture, b, two]))
    assert got.tolist() == [1 * 4 + 2, 0, 16, -1]


def test_code_table_names_the_move_most_often_played_under_a_code():
    import numpy as np

    from videoworld.eval.frames import code_table_accuracy

    train = (np.array([5, 5, 5, 7, 9]), np.array([10, 10, 3, 4, 81]))  # code 5 -> 10 (2 of 3), 7 -> 4, 9 -> pass
    held = (np.array([5, 5, 7, 8, 9]), np.array([10, 3, 4, 4, 81]))  # code 8 never seen in training: wrong
    r = code_table_accuracy(train, held)
    assert r == {"accuracy": 3 / 5, "unseen": 1 / 5, "codes": 3, "train_clips": 5}
    by = code_table_accuracy(train, held, colours=np.array([1, 1, 2, 2, 0]))  # black, black, white, white, a pass
    assert by["by_colour"] == {"black": 1 / 2, "white": 1 / 2}
    assert by["codes_by_colour"] == {"black": 1, "white": 2}  # black's two moves under one code


def test_value_position_puts_the_keys_position_in_what_a_query_reads():
    torch.manual_seed(4)
    plain = LatentDynamicsModel(CFG)
    placed = LatentDynamicsModel(LDMConfig(**{**CFG.__dict__, "value_position": True}))
    placed.load_state_dict(plain.state_dict())  # the same weights: the option adds no parameter
    feats = plain.features(_clip(seed=4))
    assert not torch.allclose(plain.queries(feats), placed.queries(feats))
    with torch.no_grad():
        placed.queries.pos.zero_()
        placed.queries.frame.zero_()
        plain.queries.pos.zero_()
        plain.queries.frame.zero_()
    assert torch.allclose(plain.queries(feats), placed.queries(feats))  # no position: the plain values


def test_a_clip_alone_runs_the_causal_convolutions_as_frames_and_gets_the_same_features():
    """``CausalConv3d`` at a player's batch (one clip) runs one 2D convolution per frame over the frames it reads:
    the same features as the 3D convolution of a training batch, frame for frame, and therefore the same codes up to
    float rounding."""
    from videoworld.models import ldm as L

    torch.manual_seed(0)
    m = L.LatentDynamicsModel(L.PRESETS["tiny"]).eval()
    clips = torch.rand(3, 6, 3, 32, 32) * 2 - 1
    with torch.no_grad():
        batch = m.features(clips)  # 3 clips: the 3D convolutions
        alone = torch.cat([m.features(clips[i : i + 1]) for i in range(3)])  # one clip: frames as 2D convolutions
    assert clips.shape[0] > L.SMALL_BATCH
    torch.testing.assert_close(alone, batch, rtol=1e-4, atol=1e-4)


def test_either_mask_weighs_a_stone_drawn_where_none_came_like_one_missed():
    """``change_mask="either"``: a pixel the reconstruction changes (by more than ``DRAWN``) weighs as much as one the
    target changes, so painting stones everywhere costs what missing the one stone costs; "target" weighs the
    drawn one as any unchanged pixel."""
    import pytest

    from videoworld.errors import BadValue
    from videoworld.models.ldm import reconstruction_loss

    still = _clip(seed=4)[:, :1].expand(-1, 6, -1, -1, -1).clone()  # nothing changes
    moved = still.clone()
    moved[:, 1:, :, 2:4, 2:4] += 0.5  # a stone in every later frame
    missed = still[:, 1:].clone()  # the stone not drawn
    painted = moved[:, 1:].clone()
    painted[:, :, :, 9:11, 9:11] += 0.5  # the stone drawn, and a second where none came
    either = [reconstruction_loss(r, moved, 30.0, "either") for r in (missed, painted)]
    target = [reconstruction_loss(r, moved, 30.0, "target") for r in (missed, painted)]
    assert either[1] > 0.5 * either[0]  # the false stone costs about what the missed one does
    assert target[1] < 0.1 * target[0]  # weighed as an unchanged pixel, it is nearly free
    with pytest.raises(BadValue, match="change_mask"):
        reconstruction_loss(missed, moved, 30.0, "drawn")


def test_move_mask_weighs_every_move_alike_whatever_its_size_and_a_drawn_stone_like_a_missed_one():
    """``change_mask="move"``: MSE + w x the error over a frame's changed (or drawn) pixels divided by how many
    changed, so a missed 4-pixel stone (black's at 36 px) costs what a missed 9-pixel one (white's) costs, a stone
    drawn on a frame where nothing changed costs what it costs in full, and a perfect frame costs nothing."""
    from videoworld.models.ldm import move_loss, reconstruction_loss

    still = _clip(seed=5)[:, :1].expand(-1, 6, -1, -1, -1).clone()  # nothing changes
    small, big = still.clone(), still.clone()
    small[:, 1:, :, 2:4, 2:4] += 0.5  # a stone of 4 pixels
    big[:, 1:, :, 2:5, 2:5] += 0.5  # a stone of 9 pixels
    missed = still[:, 1:]
    plain = [reconstruction_loss(missed, c, 0.0) for c in (small, big)]
    move = [reconstruction_loss(missed, c, 0.3, "move") - p for c, p in zip((small, big), plain)]
    assert plain[1] > 2 * plain[0]  # plain MSE: the small stone is worth 4/9 of the big one
    torch.testing.assert_close(move[0], move[1])  # per move: the same
    torch.testing.assert_close(move[0], torch.tensor(0.3 * 0.25))  # its pixels' mean squared error, 0.5 ** 2
    assert float(reconstruction_loss(small[:, 1:], small, 0.3, "move")) == 0.0
    drawn = small[:, 1:].clone()  # a 4-pixel stone drawn on a frame where none came
    changed = torch.zeros_like(drawn[:, :, :1], dtype=torch.bool)
    hit = (drawn - still[:, 1:]).abs().amax(2, keepdim=True) > 0.25
    torch.testing.assert_close(move_loss(drawn, still[:, 1:], changed, hit), torch.tensor(4 * 0.25))


def test_stone_colour_reads_the_new_stone_and_nothing_for_a_pass_or_several():
    import numpy as np

    from videoworld.eval.frames import new_stone, stone_colour
    before = np.zeros((3, 3, 3), int)
    after = before.copy()
    after[0, 1, 1] = 1  # black's move
    after[1, 0, 2] = 2  # white's move
    moves = new_stone(before, after)  # the third: a pass
    assert moves.tolist() == [4, 2, 9]
    assert stone_colour(after, moves).tolist() == [1, 2, 0]
    assert stone_colour(after, np.array([-1, 2, 9])).tolist() == [0, 2, 0]


def test_change_input_shows_where_a_frame_changed_whatever_the_colour():
    """``change_input``: the encoder's stem reads a seventh channel, the mean over colours of ``|x_j - x_t|``: zero
    on frame t and wherever nothing changed, the same sign for a black and a white stone (a signed change of a
    black stone on the orange board is red and green down, of a white one blue up)."""
    from videoworld.go.render import render_boards_torch

    cfg = LDMConfig(**{**CFG.__dict__, "image_size": 36, "change_input": True})
    m = LatentDynamicsModel(cfg)
    assert m.encoder.stem.conv.in_channels == 7
    seen = {}
    m.encoder.stem.register_forward_hook(lambda mod, inp, out: seen.update(x=inp[0]))
    boards = torch.zeros(2, cfg.horizon + 1, 9, 9, dtype=torch.long)
    boards[0, 1:, 4, 4], boards[1, 1:, 4, 4] = 1, 2  # a black stone, a white stone at the centre
    frames = render_boards_torch(boards.reshape(-1, 9, 9), 36).reshape(2, cfg.horizon + 1, 36, 36, 3)
    clip = frames.permute(0, 1, 4, 2, 3).float() / 127.5 - 1  # (B, T, 3, S, S) in [-1, 1]
    m.features(clip)
    where = seen["x"][:, 6]  # (B, T, S, S)
    changed = (clip - clip[:, :1]).abs().amax(2) > 0  # (B, T, S, S)
    assert torch.equal(where > 0, changed) and not where[:, 0].any()
    assert changed[0].any() and changed[1].any() and (where[0][changed[0]] > 0.5).all() and (where[1][changed[1]] > 0.5).all()


def test_clip_code_scale_puts_every_code_at_unit_rms_and_unknown_scales_are_refused():
    from videoworld.errors import BadValue

    torch.manual_seed(6)
    m = LatentDynamicsModel(LDMConfig(**{**CFG.__dict__, "code_scale": "batch+clip"}))
    x = _clip(b=4, seed=6)
    x[0, 1:] = x[0, :1]  # a clip where nothing changes: its code is scaled like the others
    z = m.queries(m.features(x))  # (B, H, d)
    torch.testing.assert_close(z.pow(2).mean(-1), torch.ones(4, CFG.horizon), rtol=1e-4, atol=1e-4)
    with pytest.raises(BadValue, match="code_scale"):
        LatentDynamicsModel(LDMConfig(**{**CFG.__dict__, "code_scale": "clip"}))


def test_change_pooling_points_at_the_change_whatever_its_size():
    """``change_pooling``: one changed key pools to exactly its position, a faint change as a bright one; its change
    comes out at unit RMS; a step where nothing changed pools to zero."""
    from videoworld.models.ldm import change_pooling

    torch.manual_seed(7)
    n, c, dim = 9, 4, 5
    pos = torch.randn(n, dim)
    f = torch.randn(1, 1, n, c).expand(2, 3, n, c).clone()  # 2 clips, 3 frames, nothing changes
    delta = torch.randn(c)
    f[0, 1:, 3] += 0.01 * delta  # clip 0: a faint change at key 3 in frame 1
    f[1, 1:, 3] += 10.0 * delta  # clip 1: the same change, 1,000x brighter
    where, what = change_pooling(f, pos)  # (2, 2, dim), (2, 2, c)
    torch.testing.assert_close(where[:, 0], pos[3].expand(2, dim))
    torch.testing.assert_close(what[0, 0], what[1, 0], rtol=1e-3, atol=1e-3)
    torch.testing.assert_close(what[:, 0].pow(2).mean(-1), torch.ones(2), rtol=1e-3, atol=1e-3)
    assert where[:, 1].abs().max() == 0 and what[:, 1].abs().max() == 0  # frame 2 equals frame 1


def test_change_energy_reads_the_features_change_at_the_moves_point():
    import numpy as np

    from videoworld.eval.frames import change_energy

    feats = torch.zeros(3, 2, 2, 3, 3)  # (B, C, T, n, n): 3 clips on a 3 x 3 board
    feats[0, :, 1, 1, 2] = torch.tensor([3.0, 4.0])  # clip 0: a change of energy 25 at point 5, nothing else
    feats[1, 0, 1, 0, 0], feats[1, 0, 1, 2, 2] = 1.0, 3.0  # clip 1: energy 1 at point 0 (its move), 9 elsewhere
    got = change_energy(feats, np.array([5, 0, 9]))  # clip 2: a pass
    np.testing.assert_allclose(got[:2], [[25.0, 1.0], [1.0, 0.1]])
    assert np.isnan(got[2]).all()
