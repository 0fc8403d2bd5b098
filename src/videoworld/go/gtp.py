"""A GTP v2 client for external engines: timeouts on every command, death and hangs detected.

Every failure raises ``EngineError`` naming the engine, the command and what the engine said (the
tail of its stderr); ``GTPClient.restart()`` starts a fresh process.
"""

from __future__ import annotations

import collections
import queue
import re
import subprocess
import threading
import time
from pathlib import Path

from ..errors import UserError


class EngineError(UserError, RuntimeError):
    """The engine died, hung, or answered something that is not GTP."""

    def __init__(self, engine: str, command: str, reason: str, stderr: str = ""):
        self.engine, self.command, self.reason, self.stderr = engine, command, reason, stderr
        msg = f"engine {engine!r}, command {command!r}: {reason}"
        if stderr:
            msg += "\n  engine stderr (last lines):\n    " + "\n    ".join(stderr.splitlines()[-8:])
        super().__init__(msg)


class GTPError(RuntimeError):
    """The engine answered ``? message`` (a failure reported by the protocol, the engine is fine)."""

    def __init__(self, engine: str, command: str, message: str):
        self.engine, self.command, self.message = engine, command, message
        super().__init__(f"engine {engine!r} refused {command!r}: {message}")


class GTPClient:
    """Talk GTP to one engine subprocess."""

    def __init__(self, argv: list[str], name: str | None = None, timeout: float = 60.0,
                 log_path: str | Path | None = None, cwd: str | None = None, start: bool = True):
        self.argv = [str(a) for a in argv]
        self.name = name or Path(self.argv[0]).name
        self.timeout = timeout
        self.log_path = Path(log_path) if log_path else None
        self.cwd = cwd
        self.proc: subprocess.Popen | None = None
        self.restarts = -1
        if start:
            self.start()

    # ---------------------------------------------------------------- process
    def start(self) -> None:
        self.close()
        try:
            self.proc = subprocess.Popen(
                self.argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                cwd=self.cwd, bufsize=0,
            )
        except OSError as e:
            raise EngineError(self.name, "<start>", f"cannot start {self.argv[0]!r}: {e}") from None
        self.restarts += 1
        self._lines: queue.Queue = queue.Queue()
        self._stderr = collections.deque(maxlen=200)
        self._log = open(self.log_path, "ab") if self.log_path else None
        self._pumps = [threading.Thread(target=self._pump_stdout, args=(self.proc, self._lines), daemon=True),
                       threading.Thread(target=self._pump_stderr, args=(self.proc, self._stderr, self._log), daemon=True)]
        for t in self._pumps:
            t.start()

    @staticmethod
    def _pump_stdout(proc, lines):
        try:
            for raw in iter(proc.stdout.readline, b""):
                lines.put(raw)
        except (OSError, ValueError):  # closed by close()
            pass
        lines.put(None)

    @staticmethod
    def _pump_stderr(proc, tail, log):
        try:
            for raw in iter(proc.stderr.readline, b""):
                tail.append(raw.decode("utf-8", "replace").rstrip())
                if log and not log.closed:
                    log.write(raw)
        except (OSError, ValueError):  # closed by close()
            pass

    def restart(self) -> None:
        self.start()

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stderr_tail(self) -> str:
        return "\n".join(list(self._stderr)[-20:]) if self.proc else ""

    def close(self) -> None:
        proc, self.proc = self.proc, None
        if proc is None:
            return
        if proc.poll() is None:
            try:
                proc.stdin.write(b"quit\n")
                proc.stdin.flush()
                proc.wait(timeout=2)
            except (OSError, subprocess.TimeoutExpired):
                proc.kill()
                proc.wait()
        # the process is gone: let the pumps read their EOF before the pipes close, else a pump that had not
        # run since could read its next line from a reused descriptor (the next engine's stdout)
        for t in getattr(self, "_pumps", []):
            t.join(timeout=2)
        for f in (proc.stdin, proc.stdout, proc.stderr):
            try:
                f.close()
            except OSError:
                pass
        if getattr(self, "_log", None):
            self._log.close()
            self._log = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ---------------------------------------------------------------- protocol
    def send(self, command: str, timeout: float | None = None) -> str:
        """Send one command; return the answer text (after ``= ``), raise ``GTPError`` on ``? ...``."""
        if not self.alive():
            code = None if self.proc is None else self.proc.returncode
            raise EngineError(self.name, command, f"engine is not running (exit code {code})", self.stderr_tail())
        timeout = self.timeout if timeout is None else timeout
        try:
            self.proc.stdin.write((command.strip() + "\n").encode())
            self.proc.stdin.flush()
        except OSError as e:
            raise EngineError(self.name, command, f"engine closed its input ({e})", self.stderr_tail()) from None
        deadline = time.monotonic() + timeout
        lines: list[str] = []
        while True:
            left = deadline - time.monotonic()
            try:
                raw = self._lines.get(timeout=max(left, 0.0))
            except queue.Empty:
                self.proc.kill()
                raise EngineError(self.name, command, f"no answer within {timeout:g} s (engine killed)",
                                  self.stderr_tail()) from None
            if raw is None:
                self.proc.wait()
                raise EngineError(self.name, command, f"engine died (exit code {self.proc.returncode})",
                                  self.stderr_tail())
            line = raw.decode("utf-8", "replace").replace("\r", "").rstrip("\n")
            if not lines and not line.strip():
                continue  # stray blank lines between answers
            if line.strip() == "" and lines:
                break
            lines.append(line)
        head = lines[0]
        if not head or head[0] not in "=?":
            raise EngineError(self.name, command, f"not a GTP answer: {head[:200]!r}", self.stderr_tail())
        first = re.match(r"[=?](\d*)\s?(.*)", head).group(2)
        body = "\n".join([first.strip()] + lines[1:])
        if head[0] == "?":
            raise GTPError(self.name, command, body.strip())
        return body.strip("\n")

    def known_command(self, cmd: str) -> bool:
        try:
            return self.send(f"known_command {cmd}").strip() == "true"
        except GTPError:
            return False
