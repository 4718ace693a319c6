"""The walk over ten simulated minutes, measured from the output joints, and its picture.

    make bench        # or: .venv/bin/python bench/bench_walk.py [--seconds 600] [--png docs/walk_10min.png]

Six agents (every shipped style, and a tired one) walk with their subconscious actions on the
record backend at 30 Hz and at 100 Hz. From forward kinematics of the joint targets and the
root motion the run records (runtime.output.gait): how far the pelvis's lowest height per 2 s
drifts from the first 2 s, the lowest and highest of the lowest sole point (the floor is z = 0),
and planted-foot slip. The picture shows, for the 30 Hz run, the pelvis height and the lowest
sole point per 2 s (lowest and highest in each window) over the whole run.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from runtime import build  # noqa: E402
from runtime.body.skeleton import load_body  # noqa: E402
from runtime.output.gait import FeetTrack, track_feet  # noqa: E402
from runtime.output.progress import ProgressLine  # noqa: E402
from runtime.output.samples import JointRecorder  # noqa: E402

PRESETS = ("neutral", "happy", "sad", "angry", "worried", "tired")
WINDOW_S = 2.0


def walk(rate_hz: float, seconds: float) -> FeetTrack:
    rt = build(",".join(PRESETS), seed=1, rate_hz=rate_hz, backend=None)
    rt.recorder = JointRecorder(None, rt.joint_names, ())
    line = ProgressLine()
    for _ in range(int(round(seconds * rate_hz))):
        rt.tick()
        if line.due():
            line.show(f"  {rate_hz:g} Hz: {rt.t_s:6.0f} / {seconds:g} simulated s")
    line.clear()
    s = rt.recorder.arrays()
    return track_feet(load_body(), s["targets_rad"], s["root_m"], s["heading_rad"], s["times"])


def windows(x: np.ndarray, per: int) -> tuple[np.ndarray, np.ndarray]:
    """Lowest and highest of x (T, n) in each window of ``per`` samples: (windows, n) each."""
    k = len(x) // per
    w = x[: k * per].reshape(k, per, -1)
    return w.min(axis=1), w.max(axis=1)


def draw(track: FeetTrack, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    per = int(round(WINDOW_S / np.diff(track.times_s).mean()))
    t_min = track.times_s[: (len(track.times_s) // per) * per: per] / 60.0
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for k, name in enumerate(PRESETS):
        lo, hi = windows(track.pelvis_m[..., 2], per)
        top.fill_between(t_min, lo[:, k], hi[:, k], alpha=0.3, color=f"C{k}", label=name)
        flo, fhi = windows(1000 * track.lowest_m, per)
        bottom.plot(t_min, flo[:, k], lw=1.2, color=f"C{k}")
        bottom.plot(t_min, fhi[:, k], lw=1.2, color=f"C{k}", ls="--")
    top.set_ylabel("pelvis height (m)")
    top.set_ylim(0.4, 1.0)
    top.legend(ncol=6, fontsize=8, loc="lower center")
    top.set_title("ten simulated minutes at 30 Hz: lowest and highest in each 2 s")
    bottom.set_ylabel("lowest sole point (mm)\nsolid: lowest, dashed: highest")
    bottom.set_ylim(-20, 20)
    bottom.axhline(0, color="k", lw=0.5)
    bottom.set_xlabel("simulated minutes")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=600.0)
    p.add_argument("--png", default="docs/walk_10min.png", help="the picture (of the 30 Hz run)")
    args = p.parse_args()
    print(f"walk over {args.seconds:g} simulated s ({', '.join(PRESETS)}), measured from the output joints")
    print(f"{'rate Hz':>8}{'agent':>9}{'pelvis sink mm':>16}{'pelvis rise mm':>16}{'sole low mm':>13}"
          f"{'sole high mm':>14}{'slip mm/s':>11}")
    for rate_hz in (30.0, 100.0):
        track = walk(rate_hz, args.seconds)
        per = int(round(WINDOW_S * rate_hz))
        lows, _ = windows(track.pelvis_m[..., 2], per)
        drift = lows - lows[0]
        slip = track.slip_m_s()
        for k, name in enumerate(PRESETS):
            print(f"{rate_hz:>8g}{name:>9}{-1000 * drift[:, k].min():>16.1f}{1000 * drift[:, k].max():>16.1f}"
                  f"{1000 * track.lowest_m[:, k].min():>13.1f}{1000 * track.lowest_m[:, k].max():>14.1f}"
                  f"{1000 * slip[k]:>11.2f}", flush=True)
        if rate_hz == 30.0 and args.png:
            draw(track, args.png)
            print(f"picture: {args.png}")


if __name__ == "__main__":
    main()
