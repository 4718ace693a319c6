"""Benchmark of amble's Dynamixel backend on the emulated bus with wire time.

    make bench        # or: .venv/bin/python bench/bench_bus.py [--seconds S]

What is timed is ``drivers.dynamixel.backend.DynamixelBackend`` itself, opened with the
shipped rig (``configs/rigs/upper_body_xl430.yaml``, 14 servos) on the canonical skeleton's
joints: each cycle is one ``write`` (mapping to the rig's joints, clamps, rate limits, one
Sync Write of Goal Position) and one ``read`` (Fast Sync Read of Present Position, or Sync
Read on old firmware, and the health poll of one servo when due). The servos are an emulated
bus in a process of their own (``amble bus emulate --wire-time``: 10 bits per byte at the
baud, so its CPU is not counted) at 1 Mbps; the backend sets Return Delay Time 0 at start-up.

Reported: cycles per second as fast as the link allows, against the wire-time bound for the
bytes the backend really sends and receives (counted from a run on an in-process emulator's
wire capture: the cycle's packets, plus the health poll's share of the line); and the
backend's CPU at a 100 Hz control rate, as process CPU time over wall time (time.process_time).
Aims: at least 80 % of the bound; under 20 % of one core at 100 Hz.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import signal
import subprocess
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the amble command does (runtime/cli.py)
import numpy as np  # noqa: E402

from drivers.dynamixel import tables  # noqa: E402
from drivers.dynamixel.backend import DynamixelBackend  # noqa: E402
from drivers.dynamixel.emulator import EmulatedBus, PacketReader, ServoSpec  # noqa: E402
from drivers.dynamixel.rig import load_rig  # noqa: E402
from runtime.body.skeleton import load_body  # noqa: E402
from runtime.output.progress import LogHandler  # noqa: E402

RIG = "upper_body_xl430"
BAUD = 1_000_000
CONTROL_RATE_HZ = 100.0
WARMUP_CYCLES = 100
CALIBRATION_CYCLES = 200


def canonical_targets(n_joints: int) -> np.ndarray:
    """(1, n_joints) rad: a slow sine over the canonical joints (the rig maps, clamps and rate-limits it)."""
    phase = np.arange(n_joints)
    return 0.3 * np.sin(2 * np.pi * 0.5 * time.monotonic() + phase)[None]


class Wire:
    """Bytes per control cycle and per health poll, counted on an in-process emulator's wire capture."""

    def __init__(self, firmware: int | None) -> None:
        rig = load_rig(RIG)
        joints = load_body(rig.body).dofs
        servos = [ServoSpec(j.servo_id, j.model.name, firmware=firmware) for j in rig.joints]
        with EmulatedBus(servos, baud=BAUD, return_delay_us=0) as bus:
            backend = DynamixelBackend(rig, port=bus.port)
            backend.open(joints, 1, 1.0 / CONTROL_RATE_HZ)
            try:
                with bus.capture() as wire:
                    for _ in range(CALIBRATION_CYCLES):
                        backend.write(canonical_targets(len(joints)))
                        backend.read()
            finally:
                backend.close()
        requests = PacketReader().feed(b"".join(r.data for r in wire if r.direction == "request"))
        replies = PacketReader().feed(b"".join(r.data for r in wire if r.direction == "reply"))
        table = tables.control_table(rig.joints[0].model.name)
        first, last = table["Hardware Error Status"], table["Bus Watchdog"]
        poll_params = 1 + last.address + last.size - first.address  # error byte, then the polled items
        position_params = 1 + table["Present Position"].size  # a servo's own reply to a sync read
        group = (tables.Instruction.SYNC_WRITE, tables.Instruction.SYNC_READ, tables.Instruction.FAST_SYNC_READ)
        polls = [p for p in requests if p.instruction == tables.Instruction.READ]
        group_replies = [p for p in replies if p.id == tables.BROADCAST_ID or len(p.params) == position_params]
        self.cycle_bytes = (sum(p.wire_bytes for p in requests if p.instruction in group)
                            + sum(p.wire_bytes for p in group_replies)) / CALIBRATION_CYCLES
        self.poll_bytes = (sum(p.wire_bytes for p in polls)
                           + sum(p.wire_bytes for p in replies if len(p.params) == poll_params)) / max(len(polls), 1)
        self.polls_per_s = len(rig.joints) / rig.faults.hardware_error_poll_s
        self.other = [p.instruction for p in requests if p.instruction not in (*group, tables.Instruction.READ)]

    def poll_share(self) -> float:
        """Fraction of the line's time the health polls take."""
        return self.polls_per_s * self.poll_bytes * tables.BITS_PER_BYTE / BAUD

    def bound_per_s(self) -> float:
        """Cycles per second the line could carry: what the health polls leave, over the cycle's bytes."""
        return (1.0 - self.poll_share()) * BAUD / (tables.BITS_PER_BYTE * self.cycle_bytes)


class Emulator:
    """``amble bus emulate --rig RIG --wire-time`` in its own process; ``port`` is its pty."""

    def __init__(self, firmware: int | None) -> None:
        command = [sys.executable, "-m", "runtime.cli", "bus", "emulate", "--rig", RIG, "--baud", str(BAUD),
                   "--wire-time"] + (["--firmware", str(firmware)] if firmware is not None else [])
        self.proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        self.port = self.proc.stdout.readline().strip()  # type: ignore[union-attr]

    def __enter__(self) -> Emulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(timeout=10)


def opened(port: str) -> tuple[DynamixelBackend, int]:
    backend = DynamixelBackend(RIG, port=port)
    joints = load_body(backend.rig.body).dofs
    backend.open(joints, 1, 1.0 / CONTROL_RATE_HZ)
    return backend, len(joints)


def max_rate(port: str, seconds: float) -> tuple[float, int]:
    """(write + read cycles per second as fast as the link allows, comm errors meanwhile)."""
    backend, n = opened(port)
    try:
        for _ in range(WARMUP_CYCLES):
            backend.write(canonical_targets(n))
            backend.read()
        errors, cycles = backend.stats.comm_errors, 0
        start = time.perf_counter()
        while time.perf_counter() - start < seconds:
            backend.write(canonical_targets(n))
            backend.read()
            cycles += 1
        return cycles / (time.perf_counter() - start), backend.stats.comm_errors - errors
    finally:
        backend.close()


def cpu_at(port: str, rate_hz: float, seconds: float) -> tuple[float, int, int, int]:
    """(fraction of one core the backend used, cycles, cycles that started late, comm errors) at rate_hz."""
    backend, n = opened(port)
    try:
        period_s = 1.0 / rate_hz
        cycles, late, errors = int(seconds * rate_hz), 0, backend.stats.comm_errors
        wall0, cpu0 = time.perf_counter(), time.process_time()
        for k in range(cycles):
            late += time.perf_counter() - (wall0 + k * period_s) > period_s
            backend.write(canonical_targets(n))
            backend.read()
            time.sleep(max(0.0, wall0 + (k + 1) * period_s - time.perf_counter()))
        cpu = (time.process_time() - cpu0) / (time.perf_counter() - wall0)
        return cpu, cycles, late, backend.stats.comm_errors - errors
    finally:
        backend.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="duration of each measurement (default 5)")
    args = parser.parse_args()
    if not 0 < args.seconds < math.inf:
        parser.error(f"--seconds must be a positive number, got {args.seconds:g}")
    log = logging.getLogger("amble")  # the backend's warnings (a stall, a lost servo) on lines of their own
    log.addHandler(LogHandler(sys.stderr))
    log.setLevel(logging.WARNING)
    log.propagate = False

    rig = load_rig(RIG)
    print(f"amble bus benchmark: DynamixelBackend, rig {RIG} ({len(rig.joints)} servos) on the canonical skeleton, "
          f"emulated bus in its own process at {BAUD} baud with wire time, return delay 0 us")
    print(f"{'cycle (write + read)':<30}{'bytes':>7}{'poll share':>12}{'bound/s':>10}{'cycles/s':>10}"
          f"{'ratio':>8}{'comm errors':>13}")
    old = tables.FAST_SYNC_READ_MIN_FIRMWARE - 1
    for label, firmware in (("sync write + fast sync read", None), (f"sync write + sync read (fw {old})", old)):
        wire = Wire(firmware)
        if wire.other:  # re-arms after a stall of this host: not part of a cycle, and not counted in it
            print(f"  (the calibration run also sent {len(wire.other)} other packets: is the machine busy?)")
        bound, poll_share = wire.bound_per_s(), wire.poll_share()
        with Emulator(firmware) as emulator:
            rate, errors = max_rate(emulator.port, args.seconds)
        print(f"{label:<30}{wire.cycle_bytes:>7.0f}{poll_share:>12.1%}{bound:>10.1f}{rate:>10.1f}"
              f"{rate / bound:>8.0%}{errors:>13}", flush=True)
    with Emulator(None) as emulator:
        cpu, cycles, late, errors = cpu_at(emulator.port, CONTROL_RATE_HZ, args.seconds)
    print(f"backend CPU at {CONTROL_RATE_HZ:g} Hz (fast sync read): {cpu:.1%} of one core "
          f"({cycles} cycles, {late} late, {errors} comm errors)")
    print("aims: >= 80 % of the wire-time bound; < 20 % of one core at 100 Hz")


if __name__ == "__main__":
    main()
