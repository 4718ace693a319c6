"""Benchmark of the servo link: the real dynamixel_sdk against the emulated bus with wire time.

    make bench        # or: .venv/bin/python bench/bench_bus.py [--seconds S]

For the shipped 14-servo rig (``configs/rigs/upper_body_xl430.yaml``) on an emulated bus in
a separate process (``amble bus emulate --wire-time``, so its CPU is not counted) at 1 Mbps
with Return Delay Time 0, it reports control cycles per second — GroupSyncWrite of Goal
Position plus GroupFastSyncRead of Present Position (and, for comparison, plain sync read) —
the wire-time bound for the same bytes (10 bits per byte at the baud), their ratio, and the
client's CPU use at 100 Hz (process CPU time over wall time, as the backend sets the serial
timeout to 1 ms). Aims (issue 4): at least 80 % of the bound; under 20 % of one core at 100 Hz.
"""

from __future__ import annotations

import argparse
import math
import signal
import subprocess
import sys
import time

from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, GroupSyncWrite, PacketHandler, PortHandler

from drivers.dynamixel import tables
from drivers.dynamixel.bus_cli import rig_servos

RIG = "upper_body_xl430"
BAUD = 1_000_000
GOAL, GOAL_BYTES = 116, 4  # Goal Position
PRESENT, PRESENT_BYTES = 132, 4  # Present Position
RETURN_DELAY_TIME, TORQUE_ENABLE = 9, 64
WARMUP_CYCLES = 200
CONTROL_RATE_HZ = 100.0


def packet_bytes(n: int) -> dict[str, int]:
    """Bytes on the wire per cycle for n servos (goals 0..4095 never need byte stuffing).

    Instruction packet: header 4, id 1, length 2, instruction 1, parameters, CRC 2.
    """
    sync_write = 10 + 4 + n * (1 + GOAL_BYTES)
    read_request = 10 + 4 + n
    fast_reply = 8 + n * (PRESENT_BYTES + 4)  # header..0x55, then error, id, data, CRC per servo
    sync_replies = n * (11 + PRESENT_BYTES)  # one status packet each
    return {"fast": sync_write + read_request + fast_reply, "sync": sync_write + read_request + sync_replies}


class Client:
    """The control loop's side of the bus: what the Dynamixel backend does each tick."""

    def __init__(self, port_name: str, ids: list[int]) -> None:
        self.port = PortHandler(port_name)
        if not self.port.openPort() or not self.port.setBaudRate(BAUD):
            raise SystemExit(f"cannot open {port_name}")
        self.port.ser.timeout = tables.SERIAL_TIMEOUT_S
        self.ph = PacketHandler(2.0)
        self.ids = ids
        for i in ids:  # start-up: return delay 0 is an EEPROM write, so with torque off
            for address, value in ((TORQUE_ENABLE, 0), (RETURN_DELAY_TIME, 0), (TORQUE_ENABLE, 1)):
                result, error = self.ph.write1ByteTxRx(self.port, i, address, value)
                if result != COMM_SUCCESS or error:
                    raise SystemExit(f"servo {i}: set-up write failed ({result}, error {error})")
        self.write = GroupSyncWrite(self.port, self.ph, GOAL, GOAL_BYTES)
        self.read = GroupSyncRead(self.port, self.ph, PRESENT, PRESENT_BYTES)
        for i in ids:
            self.write.addParam(i, [0, 8, 0, 0])
            self.read.addParam(i)
        self.cycle_count = 0

    def cycle(self, fast: bool) -> bool:
        """One control cycle: sync-write every goal, then read every present position."""
        self.cycle_count += 1
        for k, i in enumerate(self.ids):
            goal = 2048 + int(300 * math.sin(0.01 * self.cycle_count + k))
            self.write.changeParam(i, list(goal.to_bytes(4, "little")))
        self.write.txPacket()
        return (self.read.fastSyncRead() if fast else self.read.txRxPacket()) == COMM_SUCCESS

    def close(self) -> None:
        self.port.closePort()


def max_rate(client: Client, fast: bool, seconds: float) -> tuple[float, int]:
    """(cycles per second as fast as the link allows, failed cycles)."""
    for _ in range(WARMUP_CYCLES):
        client.cycle(fast)
    failed = cycles = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        failed += not client.cycle(fast)
        cycles += 1
    return cycles / (time.perf_counter() - start), failed


def cpu_at(client: Client, rate_hz: float, seconds: float) -> tuple[float, int, int]:
    """(fraction of one core the client used, cycles run, failed) at a fixed control rate."""
    period_s = 1.0 / rate_hz
    n = int(seconds * rate_hz)
    failed = 0
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for k in range(1, n + 1):
        failed += not client.cycle(fast=True)
        time.sleep(max(0.0, wall0 + k * period_s - time.perf_counter()))
    return (time.process_time() - cpu0) / (time.perf_counter() - wall0), n, failed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="duration of each measurement (default 5)")
    args = parser.parse_args()

    pairs, rig_baud = rig_servos(RIG)
    ids = [i for i, _ in pairs]
    emulator = subprocess.Popen([sys.executable, "-m", "runtime.cli", "bus", "emulate", "--rig", RIG,
                                 "--baud", str(BAUD), "--wire-time"],
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        port_name = emulator.stdout.readline().strip()  # type: ignore[union-attr]
        client = Client(port_name, ids)
        sizes = packet_bytes(len(ids))
        print(f"amble bus benchmark: {len(ids)} servos (rig {RIG}) on the emulated bus in its own process, "
              f"{BAUD} baud, wire time on, return delay 0 us")
        print(f"{'cycle':<30}{'bytes':>7}{'bound/s':>10}{'cycles/s':>10}{'ratio':>8}{'failed':>8}")
        for label, key, fast in (("sync write + fast sync read", "fast", True),
                                 ("sync write + sync read", "sync", False)):
            bound = BAUD / (tables.BITS_PER_BYTE * sizes[key])
            rate, failed = max_rate(client, fast, args.seconds)
            print(f"{label:<30}{sizes[key]:>7}{bound:>10.1f}{rate:>10.1f}{rate / bound:>8.0%}{failed:>8}", flush=True)
        cpu, cycles, failed = cpu_at(client, CONTROL_RATE_HZ, args.seconds)
        print(f"client CPU at {CONTROL_RATE_HZ:g} Hz (fast sync read): {cpu:.1%} of one core "
              f"({cycles} cycles, {failed} failed)")
        print("aims: >= 80 % of the wire-time bound; < 20 % of one core at 100 Hz")
        client.close()
    finally:
        emulator.send_signal(signal.SIGTERM)
        emulator.wait(timeout=10)


if __name__ == "__main__":
    main()
