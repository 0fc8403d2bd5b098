"""``videoworld report``: a run folder -> one self-contained HTML page and Markdown, with the probes."""

import json
import shutil
import subprocess

import numpy as np
import pytest
import torch
from tests_support import random_store

from videoworld.data.tokens import tokenize
from videoworld.eval import probes
from videoworld.models.checkpoint import load_model, save_model_file
from videoworld.models.ldm import LatentDynamicsModel, LDMConfig
from videoworld.models.tokenizer import FrameTokenizer, TokenizerConfig
from videoworld.train.recipes import get_recipe, run


def test_move_buckets_and_embedding_fallback():
    assert probes.move_bucket(None, -1, 9) == 0  # a pass
    assert probes.move_bucket(40, 41, 9) == 1 and probes.move_bucket(40, 58, 9) == 2  # one / two rows away
    assert probes.move_bucket(0, 80, 9) == 4 and probes.move_bucket(None, 3, 9) == 5
    x = np.random.default_rng(0).normal(size=(50, 6))
    pts, how = probes.embed_2d(x, "pca")
    assert pts.shape == (50, 2) and how == "PCA"
    assert pts[:, 0].var() >= pts[:, 1].var()  # first principal axis first


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, gnugo):
    from videoworld.data.testset import TestsetConfig, build_testset
    from videoworld.eval.report import write_report
    from videoworld.go.elo import fit_ratings

    root = tmp_path_factory.mktemp("run")
    random_store(root / "gobench" / "train", games=4, max_moves=30)
    random_store(root / "gobench" / "test_games", games=2, seed=11, max_moves=30)
    build_testset(root / "gobench" / "test_games", root / "gobench" / "testset",
                  TestsetConfig(oracle="gnugo:1", skip_opening=4, positions=6, chunk=3), workers=2, progress=False)
    torch.manual_seed(0)
    tcfg = TokenizerConfig(image_size=16, grid=4, width=8, channel_mult=(1, 2))
    lcfg = LDMConfig(image_size=16, horizon=3, width=8, channel_mult=(1, 2), dim=32, heads=2, depth=1)
    m = root / "models"
    m.mkdir()
    save_model_file(m / "tok.safetensors", "tokenizer", tcfg, FrameTokenizer(tcfg).state_dict())
    save_model_file(m / "ldm.safetensors", "ldm", lcfg, LatentDynamicsModel(lcfg).state_dict())
    tok, ldm = load_model(m / "tok.safetensors")[0], load_model(m / "ldm.safetensors")[0]
    tokenize(tok, ldm, root / "gobench" / "train", m / "tokens", progress=False,
             sources={"tokenizer": str(m / "tok.safetensors"), "ldm": str(m / "ldm.safetensors")})
    for layout in ("videoworld", "video"):
        r = get_recipe("transformer", "tiny", data={"layout": layout, "context": 3}, steps=4, batch_size=4, eval_every=0,
                       ckpt_every=2)
        run("transformer", r, m / "tokens", m / f"transformer-{layout}", progress=False)
    from videoworld.eval.curve import learning_curve

    rows = learning_curve(m / "transformer-videoworld", "videoworld", root / "gobench" / "testset", "@retries=1", limit=2)
    block = json.loads((m / "transformer-videoworld" / "config.json").read_text())["model"]["block_size"]
    assert [r["step"] for r in rows] == [2, 4] and [r["tokens"] for r in rows] == [2 * 4 * block, 4 * 4 * block]
    assert all(r["positions"] == 2 and 0 <= r["legal_rate_first_sample"] <= 1 for r in rows)
    (root / "eval" / "random").mkdir(parents=True)
    (root / "eval" / "random" / "metrics.json").write_text(json.dumps(
        {"player": "random", "positions": 6, "legal_rate": 1.0, "action_accuracy": 0.0, "action_value": 0.5}))
    games = [("random", "gnugo:1", "W"), ("gnugo:1", "random", "B")] * 3
    (root / "tournament" / "games").mkdir(parents=True)
    (root / "tournament" / "games" / "0000.sgf").write_text("(;SZ[9])")
    write_report(root / "tournament", fit_ratings(games), games)
    return root


def test_report_has_every_section_and_renders(run_dir, tmp_path):
    from videoworld.train.run_report import write_run_report

    res = write_run_report(run_dir, oracle="gnugo:1", positions=4, maps="pca")
    page = (run_dir / "report.html").read_text()
    for section in ("Models", "Generated next frames", "imagination", "Latent code maps", "Intervention",
                    "Video-GoBench metrics", "Table 1 rows", "Learning curves"):
        assert section in page, section
    assert page.count("data:image/png;base64,") >= 6 and 'href="tournament/games/0000.sgf"' in page
    md = (run_dir / "report.md").read_text()
    assert "](report_files/imagination.png)" in md and "| random |" in md
    im = res["imagination"]
    assert im["positions"] == 4 and 0 <= im["reply_readable_rate"] <= im["first_readable_rate"] <= 1
    assert set(res["intervention"]) == {"as predicted", "code 1 random", "all codes random"}
    assert all(m["positions"] == 6 for m in res["intervention"].values())

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("Chromium not installed (make test installs Debian's chromium)")
    shot = tmp_path / "shot.png"
    subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                    "--window-size=1200,2400", f"--screenshot={shot}", (run_dir / "report.html").as_uri()],
                   check=True, capture_output=True, timeout=120)
    from PIL import Image

    img = np.asarray(Image.open(shot).convert("L"))
    assert img.shape == (2400, 1200)
    assert img.std() > 20 and (img < 100).mean() > 0.01  # text, tables and figures, not a blank page


def test_report_cli_without_probes(run_dir, capsys):
    from videoworld.cli import main

    assert main(["report", str(run_dir), "--no-probes"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == f"report: {run_dir / 'report.html'}"


def test_the_win_rate_figure_fits_long_player_specs(tmp_path):
    """Player specs with paths and options are shortened on the figure's axes, so its layout fits (no warning)."""
    import warnings

    from videoworld.eval.report import axis_label, winrate_heatmap

    long = "videoworld:runs/out/vw/base@reader=idm@idm=src/videoworld/pretrained/idm.safetensors@retries=3"
    assert axis_label("random") == "random" and len(axis_label(long)) == 32 and axis_label(long).endswith("retries=3")
    games = [("random", long, "W"), (long, "random", "B"), ("random", long + "x", "B"), (long + "x", "random", "W")]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert winrate_heatmap(games, tmp_path / "w.png").stat().st_size > 0
