"""Test helper: ``amble serve`` started as a user starts it (a subprocess of the CLI), on loopback ports it picks itself."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
_START_S = 120.0  # generous: a busy machine imports pybullet and FastAPI slowly; not a timing assertion


class Served:
    """A running ``amble serve``: its process, the URLs it printed, and an HTTP client for its API."""

    def __init__(self, tmp_path: Path, *args: object, token: str | None = None) -> None:
        self.trace = tmp_path / "serve.jsonl"
        command = [sys.executable, "-u", "-m", "runtime.cli", "serve", "--http-port", "0", "--panel-port", "0",
                   "--trace", self.trace, "--styles-dir", tmp_path / "styles", *args]
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        self._stderr = (tmp_path / "serve.stderr").open("w+")
        self.proc = subprocess.Popen([str(c) for c in command], cwd=tmp_path, stdout=subprocess.PIPE,
                                     stderr=self._stderr, text=True, env=env,
                                     preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        self.printed: list[str] = []
        self._reader = threading.Thread(target=lambda: self.printed.extend(iter(self.proc.stdout.readline, "")),
                                        daemon=True)
        self._reader.start()
        self.urls: dict[str, str] = {}
        deadline = time.monotonic() + _START_S
        while not any("Ctrl-C" in line for line in list(self.printed)):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.kill()
                raise AssertionError(f"amble serve did not start: {''.join(self.printed)}{self.stderr()}")
            time.sleep(0.05)
        for line in list(self.printed):
            if m := re.match(r"(panel|api): (http://\S+?)(/api/state)?[\s(]", line):
                self.urls[m[1]] = m[2].rstrip("/")
        headers = {"authorization": f"Bearer {token}"} if token else {}
        self.http = httpx.Client(base_url=self.urls["api"], headers=headers, timeout=30.0)

    @property
    def ws_url(self) -> str:
        return self.urls["api"].replace("http://", "ws://") + "/api/events"

    def state(self) -> dict:
        response = self.http.get("/api/state")
        assert response.status_code == 200, response.text
        return response.json()

    def stop(self, signum: int | None = None, timeout_s: float = 60.0) -> tuple[int, str, str]:
        """End it (a signal, or POST /api/stop when None); its exit code and what it printed."""
        if signum is None:
            assert self.http.post("/api/stop").status_code == 202
        else:
            self.proc.send_signal(signum)
        try:
            self.proc.wait(timeout_s)
        finally:
            self.kill()
        return self.proc.returncode, "".join(self.printed), self.stderr()

    def stderr(self) -> str:
        self._stderr.seek(0)
        return self._stderr.read()

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self._reader.join(10)
        if hasattr(self, "http"):
            self.http.close()
