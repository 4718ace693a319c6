"""``amble bus scan|emulate``: list the servos on a port; serve an emulated bus on a pseudo-terminal.

Wired into ``runtime/cli.py`` by ``add_bus_parser`` (the sub-commands) and ``run_bus`` (their
handler). ``scan`` uses the real SDK; ``emulate`` runs ``emulator.EmulatedBus`` until Ctrl-C
or SIGTERM, printing the port path alone on stdout's first line so scripts can read it. The
SDK and pyserial are imported only when a command runs.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from collections import Counter
from dataclasses import dataclass
from typing import Any

from runtime.base.errors import BusError, InputError

from . import tables

SCAN_BAUDS = (1_000_000, 57_600, 115_200, 2_000_000, 3_000_000, 4_000_000)  # tried in order without --baud
SCAN_TRIES = 3  # per question to each servo: one reply missed on a busy host is not a "no"
_X_SERIES = tables.control_table("XL430-W250")  # every X-series model has these items at these addresses


def add_bus_parser(subparsers: Any) -> None:
    """Add ``bus scan`` and ``bus emulate`` to the ``amble`` sub-command parsers."""
    bus = subparsers.add_parser("bus", help="scan a Dynamixel bus, or emulate one on a pseudo-terminal")
    sub = bus.add_subparsers(dest="bus_command", required=True, metavar="ACTION")

    scan = sub.add_parser("scan", help="list the servos on a port: IDs, models, firmware, fast sync read")
    scan.add_argument("--port", required=True, metavar="P", help="serial port, e.g. /dev/ttyUSB0")
    scan.add_argument("--baud", type=int, metavar="B",
                      help=f"baud rate (default: try {', '.join(map(str, SCAN_BAUDS))} in turn)")

    emulate = sub.add_parser("emulate", help="serve emulated servos on a pseudo-terminal; prints its path")
    emulate.add_argument("--rig", metavar="NAME", help="rig config (shipped name or YAML path): servo IDs, "
                         "models and baud from its joints")
    emulate.add_argument("--ids", metavar="LIST", help="servo IDs instead of a rig, e.g. 1-14 or 1,2,5")
    emulate.add_argument("--model", default="XL430-W250", choices=tuple(tables.MODELS),
                         help="model of the --ids servos (default XL430-W250)")
    emulate.add_argument("--baud", type=int, metavar="B",
                         help="the servos' baud rate (default: the rig's bus.baud_bps, else the factory 57600)")
    emulate.add_argument("--return-delay-us", type=int, default=500, metavar="US",
                         help="the servos' Return Delay Time (default: the factory 500 us)")
    emulate.add_argument("--firmware", type=int, metavar="N", help="firmware version the servos report (0..255)")
    emulate.add_argument("--wire-time", action="store_true",
                         help="take as long as a real line: 10 bits per byte at the baud, plus return delay")
    emulate.add_argument("--drop-rate", type=float, default=0.0, metavar="P", help="probability a reply is lost")
    emulate.add_argument("--corrupt-rate", type=float, default=0.0, metavar="P",
                         help="probability a reply has a bad CRC")
    emulate.add_argument("--truncate-rate", type=float, default=0.0, metavar="P",
                         help="probability a reply stops halfway")
    emulate.add_argument("--seed", type=int, default=0, metavar="K", help="seed of the fault draws (default 0)")


def run_bus(args: argparse.Namespace) -> int:
    """Handler of ``amble bus``; raises AmbleError subclasses for user mistakes (exit 2)."""
    check_baud("--baud", args.baud)
    return {"scan": _scan, "emulate": _emulate}[args.bus_command](args)


def check_baud(option: str, baud_bps: int | None) -> None:
    """InputError unless ``baud_bps`` is None (not given) or a rate X-series servos can be set to."""
    if baud_bps is not None and baud_bps not in tables.BAUD_RATE_BPS.values():
        raise InputError(f"{option} {baud_bps}: not a Dynamixel baud rate; choose one of: "
                         f"{', '.join(map(str, sorted(tables.BAUD_RATE_BPS.values())))}")


def cycle_s(n_servos: int, baud_bps: int, return_delay_s: float = 0.0) -> float:
    """The shortest control cycle the wire allows, s: a GroupSyncWrite of every Goal Position and a
    GroupFastSyncRead of every Present Position, 10 bits per byte at the baud, plus one return delay.

    Instruction packet: header 4, ID 1, length 2, instruction 1, address and data length 4, CRC 2;
    per servo the write carries ID + 4 goal bytes and the read request the ID; the fast reply is
    8 bytes plus error, ID, 4 data bytes and CRC per servo. USB latency and retries come on top.
    """
    sync_write = 14 + n_servos * 5
    read_request = 14 + n_servos
    fast_reply = 8 + n_servos * 8
    return (sync_write + read_request + fast_reply) * tables.BITS_PER_BYTE / baud_bps + return_delay_s


def rate_warning(n_servos: int, baud_bps: int, return_delay_s: float, rate_hz: float) -> str | None:
    """A warning when ``rate_hz`` is faster than the bus's shortest control cycle, else None."""
    needed_s = cycle_s(n_servos, baud_bps, return_delay_s)
    if 1.0 / rate_hz >= needed_s:
        return None
    return (f"--rate {rate_hz:g}: the bus cannot keep that rate: one control cycle of {n_servos} servos at "
            f"{baud_bps} bps takes at least {needed_s * 1000:.2f} ms on the wire, more than the "
            f"{1000 / rate_hz:.2f} ms tick, so ticks will overrun; use --rate {int(1 / needed_s)} or lower")


# -- scan -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Found:
    id: int
    model_number: int
    firmware: int
    fast_sync_read: bool
    hardware_error: int | None  # None when the read failed

    @property
    def model(self) -> str:
        return tables.model_name(self.model_number) or "unknown"


def scan(port_name: str, bauds: tuple[int, ...] = SCAN_BAUDS) -> tuple[int, list[Found]]:
    """Broadcast-ping ``port_name`` at each baud until servos answer; returns (baud, servos by ID).

    Raises BusError when the port cannot be opened, a baud is not one the SDK supports, or no
    servo answers at any of ``bauds``.
    """
    import serial
    from dynamixel_sdk import COMM_SUCCESS, GroupSyncRead, PacketHandler, PortHandler

    port = PortHandler(port_name)
    try:
        port.openPort()
    except (serial.SerialException, OSError) as exc:
        reason = os.strerror(exc.errno) if isinstance(exc.errno, int) else str(exc)
        raise BusError(f"cannot open serial port {port_name!r}: {reason}") from None
    try:
        ph = PacketHandler(2.0)
        for baud in bauds:
            if not port.setBaudRate(baud):
                raise BusError(f"baud {baud} is not supported by the Dynamixel SDK; use one of: "
                               f"{', '.join(map(str, SCAN_BAUDS))}")
            port.ser.timeout = tables.SERIAL_TIMEOUT_S  # setBaudRate reopens the port with timeout 0
            answered, _ = ph.broadcastPing(port)
            if not answered:
                continue
            found = []
            for servo_id, (model_number, firmware) in sorted(answered.items()):
                position = _X_SERIES["Present Position"]  # read to try Fast Sync Read
                group = GroupSyncRead(port, ph, position.address, position.size)
                group.addParam(servo_id)
                fast = any(_fast_sync_read_answers(group) for _ in range(SCAN_TRIES))
                for _ in range(SCAN_TRIES):
                    error, result, _ = ph.read1ByteTxRx(port, servo_id, _X_SERIES["Hardware Error Status"].address)
                    if result == COMM_SUCCESS:
                        break
                found.append(Found(servo_id, model_number, firmware, fast,
                                   error if result == COMM_SUCCESS else None))
            return baud, found
    finally:
        port.closePort()
    raise BusError(f"no servo answered on {port_name} at {', '.join(map(str, bauds))} baud "
                   "(check power, wiring and that the servos speak Protocol 2.0)")


def _fast_sync_read_answers(group: Any) -> bool:
    """One Fast Sync Read of ``group``; a stale reply read in place of its answer is no answer (dynamixel-sdk
    4.1.0 raises IndexError on one, see ``DynamixelBackend._fast_sync_read``)."""
    try:
        return bool(group.fastSyncRead() == 0)  # COMM_SUCCESS
    except IndexError:
        return False


def _scan(args: argparse.Namespace) -> int:
    baud, found = scan(args.port, (args.baud,) if args.baud is not None else SCAN_BAUDS)
    print(f"{args.port} at {baud} baud: {len(found)} servo{'s' if len(found) != 1 else ''}")
    print(f"{'id':>4}  {'model':>5}  {'name':<12}{'firmware':>8}  {'fast sync read':<16}hardware error")
    for f in found:
        error = "unread" if f.hardware_error is None else _hardware_error_text(f.hardware_error)
        print(f"{f.id:>4}  {f.model_number:>5}  {f.model:<12}{f.firmware:>8}  "
              f"{'yes' if f.fast_sync_read else 'no':<16}{error}")
    return 0


def _hardware_error_text(bits: int) -> str:
    if not bits:
        return "none"
    return ", ".join(e.name.lower().replace("_", " ") for e in tables.HardwareError
                     if e and bits & e)  # type: ignore[union-attr]


# -- emulate --------------------------------------------------------------------------------

def parse_ids(text: str) -> list[int]:
    """``1-3,7`` -> [1, 2, 3, 7]. Raises InputError on anything else."""
    ids: list[int] = []
    try:
        for part in text.split(","):
            lo, sep, hi = part.strip().partition("-")
            if sep and int(hi) < int(lo):
                raise InputError(f"--ids {text!r}: the range {part.strip()} is reversed; write it low to high: "
                                 f"{int(hi)}-{int(lo)}")
            ids += range(int(lo), int(hi) + 1) if sep else [int(lo)]
    except ValueError:
        raise InputError(f"--ids {text!r}: expected IDs like 1-14 or 1,2,5") from None
    if not ids or len(set(ids)) != len(ids) or not all(0 <= i <= tables.MAX_ID for i in ids):
        raise InputError(f"--ids {text!r}: expected distinct IDs in 0..{tables.MAX_ID}")
    return ids


def rig_servos(name_or_path: str) -> tuple[list[tuple[int, str]], int]:
    """The (ID, model) of every joint of a rig config, and the baud its servos are set to.

    Loads and validates the whole rig (``drivers.dynamixel.rig.load_rig``); raises ConfigError naming file and key.
    """
    from drivers.dynamixel.rig import load_rig

    rig = load_rig(name_or_path)
    return [(j.servo_id, j.model.name) for j in rig.joints], rig.bus.baud_bps


def _emulate(args: argparse.Namespace) -> int:
    from .emulator import EmulatedBus, FaultRates, ServoSpec

    if (args.rig is None) == (args.ids is None):
        raise InputError("amble bus emulate: give either --rig NAME or --ids LIST")
    for flag, p in (("--drop-rate", args.drop_rate), ("--corrupt-rate", args.corrupt_rate),
                    ("--truncate-rate", args.truncate_rate)):
        if not 0.0 <= p <= 1.0:
            raise InputError(f"{flag} must be a probability in 0..1, got {p:g}")
    if args.firmware is not None and not 0 <= args.firmware <= 255:
        raise InputError(f"--firmware {args.firmware}: a firmware version is one byte, 0..255 (e.g. 46)")
    if not (0 <= args.return_delay_us <= 508 and args.return_delay_us % 2 == 0):
        raise InputError(f"--return-delay-us {args.return_delay_us}: expected an even number of microseconds, "
                         "0..508 (the servos count it in 2 us steps)")
    if args.seed < 0:
        raise InputError(f"--seed {args.seed}: expected a whole number of 0 or more")
    if args.rig is not None:
        pairs, rig_baud = rig_servos(args.rig)
    else:
        pairs, rig_baud = [(i, args.model) for i in parse_ids(args.ids)], None
    baud = args.baud if args.baud is not None else rig_baud or 57_600
    servos = [ServoSpec(i, model, firmware=args.firmware) for i, model in pairs]
    faults = FaultRates(drop=args.drop_rate, corrupt=args.corrupt_rate, truncate=args.truncate_rate)
    bus = EmulatedBus(servos, baud=baud, return_delay_us=args.return_delay_us, wire_time=args.wire_time,
                      faults=faults, seed=args.seed)
    stop = threading.Event()
    previous = signal.signal(signal.SIGTERM, lambda signum, frame: stop.set())
    bus.start()
    try:
        print(bus.port, flush=True)
        models = ", ".join(f"{n} x {m}" for m, n in Counter(m for _, m in pairs).items())
        print(f"amble bus: emulating {len(servos)} servos ({models}), IDs {_id_text([i for i, _ in pairs])}, "
              f"at {baud} baud{', with wire time' if args.wire_time else ''}; Ctrl-C to stop",
              file=sys.stderr, flush=True)
        while not stop.wait(1.0):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        bus.stop()
        signal.signal(signal.SIGTERM, previous)
    print("amble bus: stopped", file=sys.stderr)
    return 0


def _id_text(ids: list[int]) -> str:
    """[1, 2, 3, 7] -> '1-3, 7'."""
    runs: list[list[int]] = []
    for i in sorted(ids):
        if runs and i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    return ", ".join(f"{r[0]}-{r[-1]}" if len(r) > 1 else str(r[0]) for r in runs)
