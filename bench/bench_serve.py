"""Benchmark of amble serve: the loop's tick rate with clients against its rate without.

    amble bench serve   # or: .venv/bin/python bench/bench_serve.py [--backend record] [--rate 30] [--panel N]

The claim: commands arrive on the server's threads but reach the runtime only between ticks, so a slow
client never stalls the loop. ``amble serve`` runs in a process of its own on loopback ports it picks
(the panel only with --panel); after a warm-up, two windows of the same length: idle, then loaded with
10 API clients (each looping GET /api/state, PATCH a parameter, POST a planned yawn, DELETE it), 2
WebSocket subscribers on /api/events and, with --panel N, N headless Chromium pages on the panel. A
window's tick rate is the change of /api/state's "ticks" over a monotonic clock's (each read at the
middle of its request). Also: the window's overruns, the requests/s the clients completed with their
p50 / p99 latency, the events read, and CPU in cores: of the serve process (utime + stime from
/proc/PID/stat), of this one (the clients), and of everything else (/proc/stat's busy time less those
two; a few % either way is noise): the Chromium pages, or another job spoiling the figures. The
clients share the machine with the loop: what CPU they take from it is part of what is measured.
Aim: the loaded rate within 5 % of the idle rate.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
from websockets.exceptions import WebSocketException
from websockets.sync.client import connect

ROOT = Path(__file__).resolve().parents[1]
START_S = 120.0  # a busy machine imports pybullet and FastAPI slowly
STOP_S = 30.0  # for the body to ease to rest before the process is killed
TIMEOUT_S = 5.0  # one request, one WebSocket handshake
PAGE_S = 60.0  # for a page to draw the panel's controls: a busy machine renders WebGL in software slowly
RAMP_S = 1.0  # the clients connect before the loaded window opens
MAX_LOOPS = 100_000  # per worker, besides the window's end
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


@contextlib.contextmanager
def served(options: list[str]) -> Iterator[tuple[int, dict[str, str]]]:
    """``amble serve OPTIONS`` on loopback: its pid and the origins it printed ({"api": ..., "panel": ...}).
    Stopped however the block ends: POST /api/stop, then a kill if it has not ended within STOP_S."""
    with tempfile.TemporaryDirectory(prefix="amble-bench-serve-") as work, open(Path(work, "stderr"), "w+") as err:
        command = [sys.executable, "-u", "-m", "runtime.cli", "serve", "--http-port", "0", "--panel-port", "0",
                   "--trace", str(Path(work, "serve.jsonl")), "--styles-dir", str(Path(work, "styles")), *options]
        proc = subprocess.Popen(command, cwd=work, env={**os.environ, "PYTHONPATH": str(ROOT)}, text=True,
                                stdout=subprocess.PIPE, stderr=err)  # stderr to a file: a full pipe would block it
        printed: list[str] = []
        reader = threading.Thread(target=lambda: printed.extend(iter(proc.stdout.readline, "")), daemon=True)
        reader.start()
        urls: dict[str, str] = {}
        try:
            deadline = time.monotonic() + START_S
            while not any("Ctrl-C" in line for line in printed):
                if proc.poll() is not None or time.monotonic() > deadline:
                    err.seek(0)
                    raise SystemExit(f"amble serve did not start:\n{''.join(printed)}{err.read()}")
                time.sleep(0.05)
            urls = {m[1]: m[2].replace("localhost", "127.0.0.1")
                    for m in re.finditer(r"^(panel|api): (http://[^/\s]+)", "".join(printed), re.M)}
            yield proc.pid, urls
        finally:
            if proc.poll() is None and "api" in urls:
                with contextlib.suppress(httpx.HTTPError):
                    httpx.post(urls["api"] + "/api/stop", timeout=TIMEOUT_S)
            else:
                proc.kill()
            try:
                proc.wait(STOP_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            reader.join(TIMEOUT_S)


def sample(http: httpx.Client, pid: int) -> tuple[float, int, int, float, float]:
    """(monotonic time at the middle of the request, ticks, overruns, CPU seconds of the serve process, of
    the whole machine)."""
    before = time.monotonic()
    state = http.get("/api/state").raise_for_status().json()
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()  # fields 3.. of proc(5)
    user, nice, system, _, _, irq, softirq, steal = map(int, Path("/proc/stat").read_text().split()[1:9])
    serve_s, machine_s = int(fields[11]) + int(fields[12]), user + nice + system + irq + softirq + steal
    middle = (before + time.monotonic()) / 2
    return middle, state["ticks"], state["overruns"], serve_s / CLOCK_TICKS, machine_s / CLOCK_TICKS


def api_client(api: str, agent: int, stop: threading.Event, done: list[tuple[float, float]],
               failed: list[str]) -> None:
    """GET the state, PATCH a parameter, POST a plan, DELETE it, over and over; done: (end time, latency)."""
    with httpx.Client(base_url=api, timeout=TIMEOUT_S) as http:
        def call(method: str, path: str, ok: tuple[int, ...], **kw: object) -> httpx.Response | None:
            start = time.monotonic()
            try:
                response = http.request(method, path, **kw)
            except httpx.HTTPError as exc:
                failed.append(f"{method} {path}: {exc!r}")
                return None
            if response.status_code not in ok:
                failed.append(f"{method} {path}: {response.status_code} {response.text[:200]}")
                return None
            end = time.monotonic()
            done.append((end, end - start))
            return response

        for k in range(MAX_LOOPS):
            if stop.is_set():
                return
            call("GET", "/api/state", (200,))
            call("PATCH", f"/api/agents/{agent}", (200,), json={"params": {"happy": k % 11 / 10}})
            plan = call("POST", f"/api/agents/{agent}/plan", (201,), json={"action": "yawn", "duration_s": 1.0})
            if plan is not None:  # 404: the yawn had already started, so it was no longer pending
                call("DELETE", f"/api/agents/{agent}/plan/{plan.json()['par']}", (204, 404))


def subscriber(api: str, stop: threading.Event, done: list[float], failed: list[str]) -> None:
    """Read /api/events until stopped; done: the arrival time of each event."""
    try:
        with connect(api.replace("http://", "ws://") + "/api/events", open_timeout=TIMEOUT_S, close_timeout=1) as ws:
            for _ in range(MAX_LOOPS * 100):
                if stop.is_set():
                    return
                with contextlib.suppress(TimeoutError):
                    ws.recv(timeout=0.5)
                    done.append(time.monotonic())
    except (OSError, WebSocketException) as exc:
        failed.append(f"/api/events: {exc!r}")


@contextlib.contextmanager
def panel_pages(url: str, n: int, nice: int) -> Iterator[None]:
    """n headless Chromium pages (Debian's chromium, driven by Playwright) open on the panel, its controls drawn;
    the browser at niceness ``nice`` (a browser on another machine takes none of the server's CPU)."""
    from playwright.sync_api import sync_playwright
    with sync_playwright() as playwright, tempfile.TemporaryDirectory() as work:
        chromium = shutil.which("chromium")
        if nice:
            chromium = str(Path(work, "chromium"))
            Path(chromium).write_text(f'#!/bin/sh\nexec nice -n {nice} {shutil.which("chromium")} "$@"\n')
            os.chmod(chromium, 0o755)
        browser = playwright.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        try:
            for _ in range(n):
                page = browser.new_page()
                page.goto(url, timeout=PAGE_S * 1000)
                page.locator("label").first.wait_for(timeout=PAGE_S * 1000)
            yield
        finally:
            browser.close()


def measure(args: argparse.Namespace, pid: int, urls: dict[str, str], http: httpx.Client, loaded: bool) -> float:
    """One window, idle or loaded; prints its row and returns its tick rate."""
    stop, done, events, failed = threading.Event(), [], [], []
    workers = [threading.Thread(target=api_client, args=(urls["api"], i % args.agents, stop, done, failed))
               for i in range(args.clients if loaded else 0)]
    workers += [threading.Thread(target=subscriber, args=(urls["api"], stop, events, failed))
                for _ in range(args.subscribers if loaded else 0)]
    try:
        with panel_pages(urls["panel"] + "/", args.panel, args.browser_nice) if loaded and args.panel else contextlib.nullcontext():
            for worker in workers:
                worker.start()
            time.sleep(RAMP_S if loaded else 0.0)
            own = time.process_time()
            t0, ticks0, over0, cpu0, all0 = sample(http, pid)
            time.sleep(args.seconds)
            t1, ticks1, over1, cpu1, all1 = sample(http, pid)
            own = time.process_time() - own
    finally:
        stop.set()
        for worker in workers:
            worker.join(2 * TIMEOUT_S)
    wall, latencies = t1 - t0, sorted(s for t, s in done if t0 <= t <= t1)
    rate, serve_cpu = (ticks1 - ticks0) / wall, cpu1 - cpu0
    row = (f"{'loaded' if loaded else 'idle':<8}{rate:>9.2f}{over1 - over0:>10}{serve_cpu / wall:>11.0%}"
           f"{own / wall:>11.0%}{(all1 - all0 - serve_cpu - own) / wall:>11.0%}")
    if latencies:
        row += (f"{len(latencies) / wall:>12.1f}{1000 * latencies[len(latencies) // 2]:>8.1f}"
                f"{1000 * latencies[int(0.99 * len(latencies))]:>8.1f}{sum(t0 <= t <= t1 for t in events):>8}")
    print(row + (f"{len(failed):>8} failed, the first: {failed[0]}" if failed else ""), flush=True)
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", default="sim", choices=("record", "sim"), help="the body (default sim)")
    parser.add_argument("--scene", default="sidewalk", help="the sim's scene (default sidewalk)")
    parser.add_argument("--agents", type=int, default=3, help="number of agents (default 3)")
    parser.add_argument("--agent", help="agent presets, a comma list (default: amble serve's)")
    parser.add_argument("--rate", type=float, default=30.0, help="control rate in Hz (default 30)")
    parser.add_argument("--seconds", type=float, default=20.0, help="length of each window (default 20)")
    parser.add_argument("--warmup", type=float, default=3.0, help="seconds before the first window (default 3)")
    parser.add_argument("--clients", type=int, default=10, help="API client threads (default 10)")
    parser.add_argument("--subscribers", type=int, default=2, help="WebSocket subscribers (default 2)")
    parser.add_argument("--panel", type=int, default=1, metavar="N", help="serve the panel and open N headless "
                        "Chromium pages on it in the loaded window (default 1; 0: no panel)")
    parser.add_argument("--browser-nice", type=int, default=0, metavar="N", help="run the panel pages' browser "
                        "at this niceness (19: as if on another machine; default 0)")
    args = parser.parse_args()
    if not 0 < args.seconds <= 3600 or not 0 <= args.warmup <= 600:
        parser.error("--seconds must be in (0, 3600] and --warmup in [0, 600]")
    if args.panel and not shutil.which("chromium"):
        print("bench_serve: no chromium on PATH (apt-get install chromium): measuring without the panel")
        args.panel = 0
    if args.panel and not (shutil.which("chromium") and importlib.util.find_spec("playwright")):
        parser.error("--panel needs Debian's chromium on PATH and Playwright for Python")
    body = ["--backend", args.backend, *(["--scene", args.scene] if args.backend == "sim" else []),
            "--agents", str(args.agents), "--rate", f"{args.rate:g}", *(["--agent", args.agent] if args.agent else []),
            *([] if args.panel else ["--no-panel"])]
    print(f"amble serve {' '.join(body)}: windows of {args.seconds:g} s after {args.warmup:g} s of warm-up; "
          f"load: {args.clients} API clients, {args.subscribers} WebSocket subscribers, {args.panel} panel pages; "
          f"{os.cpu_count()} cores")
    print(f"{'window':<8}{'ticks/s':>9}{'overruns':>10}{'serve CPU':>11}{'bench CPU':>11}{'other CPU':>11}"
          f"{'requests/s':>12}{'p50 ms':>8}{'p99 ms':>8}{'events':>8}")
    with served(body) as (pid, urls), httpx.Client(base_url=urls["api"], timeout=TIMEOUT_S) as http:
        time.sleep(args.warmup)
        try:
            idle, loaded = (measure(args, pid, urls, http, load) for load in (False, True))
        except httpx.HTTPError as exc:  # its loop took more than amble serve's 5 s to answer: far behind
            raise SystemExit(f"bench_serve: GET /api/state was not answered ({exc!r}); the loop is far behind "
                             "real time: try fewer --agents or a lower --rate") from None
    ratio = loaded / idle
    print(f"loaded / idle: {ratio:.2%} -> {'PASS' if abs(ratio - 1) <= 0.05 else 'FAIL'} (aim: within 5 %)"
          + ("" if idle >= 0.95 * args.rate else f"; idle, the body kept only {idle:.1f} of {args.rate:g} ticks/s"))


if __name__ == "__main__":
    main()
