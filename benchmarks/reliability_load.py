"""Load checks: the GTP server under 10,000 mixed commands, and a 200-game tournament with 8 workers.

1. ``videoworld gtp --player random`` as a real subprocess: 10,000 commands in a row (play, genmove,
   undo, showboard, bad vertices, unknown commands, junk, clear_board every game); the server's memory
   (RSS from /proc) and median command latency over the first and the last 1,000 commands. The
   reference is the server's own first 1,000 commands: the ratio last/first should be ~1 (no leak,
   no slowdown).
2. ``videoworld tournament --players random,gnugo:1 --games-per-pair 200 --workers 8`` on however many
   cores there are, killed once half-way and resumed: every one of the 200 games must have exactly one
   result line, and none may be lost or counted twice.
    python benchmarks/reliability_load.py [--commands 10000] [--games 200]
"""

import argparse
import json
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CLI = [sys.executable, "-m", "videoworld.cli"]


def rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return -1


def gtp_load(n: int, seed: int = 0) -> dict:
    rng = random.Random(seed)
    proc = subprocess.Popen(CLI + ["gtp", "--player", "random", "--seed", "1"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, bufsize=0)

    def ask(cmd: str) -> str:
        proc.stdin.write((cmd + "\n").encode())
        out = b""
        while not out.endswith(b"\n\n"):
            chunk = proc.stdout.read(65536)
            if not chunk:
                raise SystemExit(f"server closed its output after {cmd!r}")
            out += chunk
        return out.decode()

    ask("name")
    cols = "ABCDEFGHJ"
    lat, rss, errors = [], [], 0
    colour = "b"
    for i in range(n):
        r = rng.random()
        if i % 200 == 0:
            cmd = "clear_board"
        elif r < 0.35:
            cmd = f"play {colour} {rng.choice(cols)}{rng.randint(1, 9)}"
        elif r < 0.6:
            cmd = f"genmove {colour}"
        elif r < 0.7:
            cmd = "undo"
        elif r < 0.78:
            cmd = "showboard"
        elif r < 0.84:
            cmd = f"play {colour} {rng.choice(['Z9', 'A0', 'I5', 'J10', '??', ''])}"
        elif r < 0.9:
            cmd = rng.choice(["frobnicate", "genmove", "komi x", "boardsize 99", "play", "final_status_list nope"])
        elif r < 0.95:
            # junk after a word (a line that is empty or all comment after preprocessing gets no answer, per GTP)
            cmd = "x" + "".join(chr(rng.randint(1, 255)) for _ in range(rng.randint(1, 60))).replace("\n", " ").replace("#", "")
        else:
            cmd = rng.choice(["final_score", "list_commands", "known_command genmove", "komi 6.5"])
        t0 = time.perf_counter()
        ans = ask(cmd)
        lat.append(time.perf_counter() - t0)
        errors += ans.startswith("?")
        if ans[:1] not in "=?":
            raise SystemExit(f"command {i} {cmd!r}: not a GTP answer {ans!r}")
        if "internal error" in ans:
            raise SystemExit(f"command {i} {cmd!r}: {ans!r}")
        colour = "w" if colour == "b" else "b"
        if i % 1000 == 999:
            rss.append(rss_kib(proc.pid))
    ask("quit")
    proc.wait(timeout=10)
    first, last = statistics.median(lat[:1000]), statistics.median(lat[-1000:])
    return {"commands": n, "errors_answered": errors, "exit_code": proc.returncode, "rss_kib": rss,
            "median_ms_first_1000": 1000 * first, "median_ms_last_1000": 1000 * last,
            "latency_ratio_last_over_first": last / first, "rss_ratio_last_over_first": rss[-1] / rss[0]}


def tournament_load(games: int, workers: int = 8) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "t"
        argv = CLI + ["tournament", "--players", "random,gnugo:1", "--games-per-pair", str(games), "--max-moves", "60",
                      "--scorer", "gnugo:1", "--workers", str(workers), "--no-progress", "--out", str(out)]
        t0 = time.time()
        p = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        while p.poll() is None:  # kill -9 the whole group once half of the games are in
            done = len((out / "results.jsonl").read_text().splitlines()) if (out / "results.jsonl").exists() else 0
            if done >= games // 2:
                os.killpg(p.pid, signal.SIGKILL)
                break
            time.sleep(0.2)
        p.wait()
        at_kill = len((out / "results.jsonl").read_text().splitlines())
        subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
        ids = [r["game"] for r in rows]
        sgfs = len(list((out / "games").glob("*.sgf")))
        return {"games": games, "workers": workers, "cores": os.cpu_count(), "results_at_kill": at_kill,
                "results": len(rows), "distinct_games": len(set(ids)), "sgf_files": sgfs,
                "seconds": time.time() - t0, "ok": len(rows) == len(set(ids)) == games == sgfs}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--commands", type=int, default=10_000)
    ap.add_argument("--games", type=int, default=200)
    args = ap.parse_args()
    g = gtp_load(args.commands)
    print(f"GTP server: {g['commands']} commands ({g['errors_answered']} answered with '?'), exit {g['exit_code']}; "
          f"median latency {g['median_ms_first_1000']:.2f} ms (first 1,000) -> {g['median_ms_last_1000']:.2f} ms "
          f"(last 1,000), ratio {g['latency_ratio_last_over_first']:.2f}; RSS {g['rss_kib'][0]} -> "
          f"{g['rss_kib'][-1]} KiB, ratio {g['rss_ratio_last_over_first']:.3f}")
    t = tournament_load(args.games)
    print(f"tournament: {t['games']} games, {t['workers']} workers on {t['cores']} cores, killed at "
          f"{t['results_at_kill']} results, resumed: {t['results']} results for {t['distinct_games']} distinct games, "
          f"{t['sgf_files']} SGFs, {t['seconds']:.0f} s -> {'OK' if t['ok'] else 'LOST OR DUPLICATED RESULTS'}")
    print(json.dumps({"gtp": g, "tournament": t}))


if __name__ == "__main__":
    main()
