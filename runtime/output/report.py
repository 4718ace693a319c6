"""``amble report``: what a trace says, as a table and as a timeline picture.

Per action: sampled, started, finished and given-up counts; the expected count;
and a chi-square goodness-of-fit p-value for the sampled count (one degree of
freedom per action, and overall over all actions). The expected count is the
trace's summary (the integrated firing probability of every agent, exact even
while agent state drifts); a run killed before its summary falls back to the
header's initial rates times the span of the trace.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

from scipy import stats

from runtime.base.errors import InputError
from .plot import save
from runtime.behaviour.resources import SINGLE, Resource

_LOW_EXPECTED = 5.0  # below this the chi-square approximation is rough; the table says so


def summarize(header: dict[str, Any], events: list[dict[str, Any]], summary: dict[str, Any] | None) -> str:
    """The report table as text."""
    actions = header["actions"]
    counts = {kind: Counter(e["action"] for e in events if e["event"] == kind)
              for kind in ("sampled", "started", "finished", "gave_up")}
    counts["planned"] = Counter(e["action"] for e in events if e["event"] == "queued" and e["queue"] == "planned")
    if summary is not None:
        span_s, expected, source = summary["t"], summary["expected"], "integrated rates (trace summary)"
    else:
        span_s = max((e["t"] for e in events), default=0.0)
        expected = {a: r * span_s for a, r in header["initial_rates_hz"].items()}
        source = "initial rates x span (the run did not finish; approximate)"
    lines = [f"trace: {header['n_agents']} agent(s), {span_s:.1f} s at {header['rate_hz']:g} Hz, "
             f"seed {header['seed']}, backend {header['backend']}",
             f"expected counts from {source}",
             ""]
    if header.get("illustrative"):
        lines.insert(1, "distribution: illustrative values, not measurements")
    lines.append(f"{'action':<15}{'sampled':>9}{'expected':>10}{'p':>8}{'planned':>9}{'started':>9}{'finished':>9}"
                 f"{'gave up':>9}")
    chi2_total, dof = 0.0, 0
    for a in actions:
        o, e = counts["sampled"][a], float(expected.get(a, 0.0))
        if e > 0:
            term = (o - e) ** 2 / e
            chi2_total, dof = chi2_total + term, dof + 1
            p = f"{stats.chi2.sf(term, 1):.3f}" + ("*" if e < _LOW_EXPECTED else " ")
        else:
            p = "-"
        lines.append(f"{a:<15}{o:>9}{e:>10.1f}{p:>8}{counts['planned'][a]:>9}{counts['started'][a]:>9}"
                     f"{counts['finished'][a]:>9}{counts['gave_up'][a]:>9}")
    if dof:
        lines.append(f"overall chi-square {chi2_total:.2f} on {dof} degrees of freedom, "
                     f"p = {stats.chi2.sf(chi2_total, dof):.3f}")
    faults = [e for e in events if e["event"] == "fault"]
    if faults:
        kinds = Counter(e["kind"] for e in faults)
        lines.append("body faults: " + ", ".join(f"{k} x{n}" for k, n in kinds.items()) + " ("
                     + "; ".join(f"{e['t']:.1f} s {e['kind']} {e['joint'] or 'bus'}" for e in faults[:5])
                     + ("; ..." if len(faults) > 5 else "") + ")")
    if any(0 < float(expected.get(a, 0)) < _LOW_EXPECTED for a in actions):
        lines.append(f"* expected count below {_LOW_EXPECTED:g}: the p-value is a rough approximation")
    return "\n".join(lines)


def timeline(header: dict[str, Any], events: list[dict[str, Any]], png: str | Path,
             agents: list[int] | None = None, until_s: float | None = None) -> None:
    """Draw one row per resource per agent, one bar per running action, to a PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    agents = agents if agents is not None else list(range(min(header["n_agents"], 4)))
    if any(not 0 <= a < header["n_agents"] for a in agents):
        raise InputError(f"--show-agents {','.join(map(str, agents))}: the trace has agents "
                         f"0..{header['n_agents'] - 1}")
    end_s = max((e["t"] for e in events), default=1.0)
    until_s = min(until_s or end_s, end_s) or 1.0
    rows = [r for r in SINGLE if r is not Resource.LEGS]
    palette = plt.get_cmap("tab10").colors
    colors = {a: palette[i % len(palette)] for i, a in enumerate(header["actions"])}
    starts: dict[int, dict[str, Any]] = {}
    fig, ax = plt.subplots(figsize=(12, 1.0 + 0.32 * len(rows) * len(agents)))
    y_of = {(a, r.label): i for i, (a, r) in enumerate((a, r) for a in agents for r in rows)}
    for e in events:
        if e["agent"] not in agents:
            continue
        if e["event"] == "started":
            starts[e["par"]] = e
        elif e["event"] == "finished" and e["par"] in starts or e["event"] == "gave_up":
            s = starts.pop(e["par"], None)
            if e["event"] == "gave_up":
                for res in e["resources"]:
                    ax.plot(e["t"], y_of[(e["agent"], res)], "x", color=colors[e["action"]], ms=5)
                continue
            _bars(ax, s, e["t"], y_of, colors)
    for s in starts.values():  # still running at the end of the trace
        _bars(ax, s, end_s, y_of, colors)
    ax.set_yticks(range(len(y_of)), [f"agent {a} {res.replace('_', ' ')}" for a, res in y_of])
    ax.invert_yaxis()
    ax.set_xlim(0, until_s)
    ax.set_xlabel("time (s)")
    ax.set_title(f"amble timeline: {', '.join(header['presets'][a] for a in agents)} "
                 f"(hatched: planned; x: given up)")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c) for c in colors.values()]
    ax.legend(handles, list(colors), loc="upper center", bbox_to_anchor=(0.5, -0.35 if len(y_of) < 8 else -0.1),
              ncol=5, fontsize=8, frameon=False)
    save(fig, png, 110, "the timeline")


def _bars(ax: Any, start: dict[str, Any] | None, end_s: float, y_of: dict[tuple[int, str], int],
          colors: dict[str, Any]) -> None:
    if start is None:
        return
    for res in start["resources"]:
        ax.barh(y_of[(start["agent"], res)], end_s - start["t"], left=start["t"], height=0.7,
                color=colors[start["action"]], edgecolor="black", linewidth=0.4,
                hatch="//" if start["queue"] == "planned" else None)

