"""``amble run --plot PATH.png``: stick-figure key frames of one agent, side and front view.

A few seconds of walking, starting just before the agent's first action, one figure
every ``every_s``; each frame is labelled with its time and the actions running then,
so the motion can be judged without the simulator. Left limbs blue, right limbs red.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from runtime.base.errors import InputError
from runtime.body.skeleton import Skeleton

_WINDOW_S = 6.0


def _side(name: str) -> str:
    return "tab:blue" if name.startswith("l_") else "tab:red" if name.startswith("r_") else "0.2"


def key_frames(skeleton: Skeleton, samples: dict[str, np.ndarray], events: list[dict[str, Any]], png: str | Path,
               agent: int = 0, every_s: float = 0.5, title: str = "") -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    times = samples["times"]
    mine = [e for e in events if e.get("agent") == agent]
    first = next((e["t"] for e in mine if e["event"] == "started"), times[0])
    t0 = max(times[0], min(first - 0.5, times[-1] - _WINDOW_S))
    frames = np.searchsorted(times, np.arange(t0, min(t0 + _WINDOW_S, times[-1]) + 1e-9, every_s))
    frames = np.unique(np.clip(frames, 0, len(times) - 1))
    q = samples["targets_rad"][frames, agent].astype(float)
    world = samples["root_m"][frames, agent].astype(float)
    # Drawn in the walker's own frame: x the distance walked, y to its left, whatever its heading.
    root = np.column_stack([np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(world[:, :2], axis=0), axis=1))],
                            np.zeros(len(frames)), world[:, 2]])
    rot, pos = skeleton.fk(q, root, np.zeros(len(frames)))
    fig, (side, front) = plt.subplots(2, 1, figsize=(14, 7.5))
    for k, f in enumerate(frames):
        t = times[f]
        running = _running(mine, t)
        shift = np.array([0.0, k * 0.9, 0.0])  # front view: frames side by side
        for j, joint in enumerate(skeleton.joints):
            if joint.parent < 0:
                continue
            a, b = pos[k, joint.parent], pos[k, j]
            side.plot([a[0], b[0]], [a[2], b[2]], color=_side(joint.name), lw=1.6)
            front.plot([a[1] + shift[1], b[1] + shift[1]], [a[2], b[2]], color=_side(joint.name), lw=1.6)
        for name in ("l_hand", "r_hand", "l_toe", "r_toe", "crown", "nose"):
            base = pos[k, skeleton.sites[name][0]]
            end = skeleton.site(name, rot[k: k + 1], pos[k: k + 1])[0]
            side.plot([base[0], end[0]], [base[2], end[2]], color=_side(name), lw=1.6)
            front.plot([base[1] + shift[1], end[1] + shift[1]], [base[2], end[2]], color=_side(name), lw=1.6)
        label = f"{t:.1f} s" + ("\n" + "\n".join(running) if running else "")
        front.text(shift[1], -0.08, label, ha="center", va="top", fontsize=6.5)
        side.text(root[k, 0], skeleton.height_m + 0.05, f"{t:.1f}", ha="center", fontsize=7)
    for ax, name in ((side, "side view (x forward)"), (front, "front view, frames side by side")):
        ax.set_aspect("equal")
        ax.axhline(0.0, color="0.7", lw=0.8)
        ax.set_title(name, fontsize=9)
        ax.set_yticks([])
    front.set_xticks([])
    front.set_ylim(-0.45, skeleton.height_m + 0.1)
    fig.suptitle(title or f"amble key frames, agent {agent}")
    save(fig, png, 100, "the picture")


def save(fig: Any, png: str | Path, dpi: int, what: str) -> None:
    """Write a matplotlib figure to a PNG (creating folders) and close it; InputError if it cannot."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    try:
        Path(png).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(png, dpi=dpi)
    except OSError as exc:
        raise InputError(f"cannot write {what} to {png}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)


def _running(events: list[dict[str, Any]], t: float) -> list[str]:
    """Actions of these events running at time t (started at or before, not yet finished)."""
    started = {e["par"]: e for e in events if e["event"] == "started" and e["t"] <= t}
    for e in events:
        if e["event"] == "finished" and e["t"] <= t:
            started.pop(e["par"], None)
    return [f"{e['action'].replace('_', ' ')}" for e in started.values()]
