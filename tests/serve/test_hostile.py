"""What a hostile client or a failing servers' process does to amble serve: 4xx answers, a loop that ends cleanly."""

from __future__ import annotations

import multiprocessing
import os
import signal
from pathlib import Path

from serving import Served

import runtime
from runtime.output.trace import read_trace
from runtime.serve.api import MAX_BODY_BYTES
from runtime.serve.control import Description
from runtime.serve.process import Options, _servers


def test_an_agent_asked_for_in_the_query_is_named_as_the_query_field(served: Served) -> None:
    r = served.http.get("/api/state", params={"agent": 5})
    assert r.status_code == 422
    (problem,) = r.json()["detail"]
    assert problem["loc"] == ["query", "agent"] and "agents 0..2" in problem["msg"]


def test_a_huge_body_is_refused_before_it_is_read(served: Served) -> None:
    body = b'{"action": "' + b"a" * MAX_BODY_BYTES + b'"}'
    r = served.http.post("/api/agents/0/plan", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 413 and str(MAX_BODY_BYTES) in r.json()["detail"]


def test_the_servers_end_quietly_when_the_loop_is_gone_before_they_are_ready(tmp_path: Path) -> None:
    # Ctrl-C or SIGTERM while the servers start: the loop's end of the pipe closes before "ready" can go.
    rt = runtime.build("neutral", 1, seed=8, rate_hz=30, backend="record")
    context = multiprocessing.get_context("spawn")
    ours, theirs = context.Pipe()
    process = context.Process(target=_servers, args=(theirs, Description.of(rt, "record"),
                                                     Options("127.0.0.1", 0, None, None, tmp_path)), daemon=True)
    ours.close()
    process.start()
    theirs.close()
    process.join(120)
    assert process.exitcode == 0  # 1: a traceback (BrokenPipeError) printed to the user's terminal


def _servers_pid(pid: int) -> int:
    """The servers' process among ``pid``'s children (multiprocessing's resource tracker is one too)."""
    children = [int(c) for task in Path(f"/proc/{pid}/task").iterdir() for c in (task / "children").read_text().split()]
    (servers,) = [c for c in children if b"--multiprocessing-fork" in Path(f"/proc/{c}/cmdline").read_bytes()]
    return servers


def test_a_run_the_servers_process_left_ends_with_its_summary_and_exit_1(serve) -> None:
    s: Served = serve("--no-panel")
    assert s.state()["t_s"] > 0
    os.kill(_servers_pid(s.proc.pid), signal.SIGKILL)
    s.proc.wait(60)
    code, out, err = s.stop(signal.SIGKILL)  # already ended: this only collects what it printed
    assert code == 1, err
    assert "servers' process ended" in err and "Traceback" not in err and "ran 1 agent(s)" in out
    assert read_trace(s.trace)[2] is not None  # the summary: the trace is complete
