"""An emulated Dynamixel Protocol 2.0 servo bus on a pseudo-terminal.

Where it sits: below the hardware line, in place of a USB adapter and its servos. The
Dynamixel backend, ``amble bus scan`` and the tests open ``bus.port`` (a ``/dev/pts/N``
path) with the real ``dynamixel_sdk`` over the real pyserial; the bytes they write arrive
here and are answered as a chain of X-series servos would answer them::

    with EmulatedBus([ServoSpec(1, "XL430-W250"), ServoSpec(2, "XM430-W350")], baud=1_000_000) as bus:
        port = PortHandler(bus.port)   # ... the SDK, unchanged
        bus.state(1).position_ticks    # tests inspect and poke servo state
        bus.inject(2, Fault.DROP)      # ... and inject faults

Each servo keeps a real control table (``tables.control_table``), enforces what real servos
enforce (EEPROM only with torque off, read-only items, value ranges, Goal Position clipped to
the position limits), moves toward its goal under Profile Velocity/Acceleration, heats under
load and raises Hardware Error Status bits (with the status packet's alert bit, and torque
off for the bits selected in Shutdown). A background thread serves the pty; servo physics is
advanced lazily from the emulator's clock (the wall clock, or a manual clock a test steps).

Realism switches: ``wire_time`` (10 bits per byte at the line's baud for requests and
replies, plus each servo's Return Delay Time, slept precisely), and faults by rate (a seeded
``numpy.random.Generator``) or on demand: dropped, CRC-corrupted or truncated replies, late
replies (on demand only: held back and sent just ahead of the next reply, so the host's next
transaction reads a stale packet first, as it does when a reply misses its packet timeout),
servos that vanish and come back, overload, overheating, input voltage.

Known departures from real servos: Fast Sync/Bulk Read replies carry each servo's segment
CRC over that segment only (the SDK never checks them) and are not byte-stuffed (see
``_combined``); a servo missing from a fast read cuts the combined packet short; indirect
addressing, Clear and the backup instructions are not emulated; a write of Torque Enable = 1
while a shutdown error is latched is ignored.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import os
import selectors
import termios
import threading
import time
import tty
from collections import Counter, deque
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from runtime.base.errors import BusError

from . import tables
from .tables import (ALERT_BIT, BAUD_RATE_BPS, BITS_PER_BYTE, BROADCAST_ID, EEPROM_END, HEADER, MAX_ID,
                     MAX_PACKET_LENGTH, READ_ONLY, SIGNED, HardwareError, Instruction, OperatingMode, StatusError)

# -- wire codec: CRC-16, byte stuffing, packets ----------------------------------------------

CRC_POLYNOMIAL = 0x8005  # x^16 + x^15 + x^2 + 1, MSB first, initial value 0, no final xor


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = (crc << 1) ^ CRC_POLYNOMIAL if crc & 0x8000 else crc << 1
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes | bytearray, crc: int = 0) -> int:
    """The Protocol 2.0 CRC of ``data`` (continuing from ``crc``)."""
    table = _CRC_TABLE
    for byte in data:
        crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ byte]
    return crc


_UNSTUFFED = b"\xff\xff\xfd"
_STUFFED = b"\xff\xff\xfd\xfd"


def stuff(body: bytes) -> bytes:
    """Byte stuffing of a packet body (instruction byte to last parameter): FF FF FD -> FF FF FD FD.

    Occurrences cannot overlap (FD is not FF), so a left-to-right replace is exact.
    """
    return body.replace(_UNSTUFFED, _STUFFED)


def unstuff(body: bytes) -> bytes:
    """The inverse of ``stuff``: FF FF FD FD -> FF FF FD."""
    return body.replace(_STUFFED, _UNSTUFFED)


def encode_packet(packet_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A complete Protocol 2.0 packet: header, id, length, stuffed body, CRC (little-endian)."""
    body = stuff(bytes((instruction,)) + params)
    frame = HEADER + bytes((packet_id,)) + (len(body) + 2).to_bytes(2, "little") + body
    return frame + crc16(frame).to_bytes(2, "little")


def status_packet(servo_id: int, error: int, params: bytes = b"") -> bytes:
    """A status (reply) packet: instruction 0x55, the error byte, then the parameters."""
    return encode_packet(servo_id, Instruction.STATUS, bytes((error,)) + params)


@dataclass(frozen=True)
class Packet:
    """One packet as decoded off the wire. params: unstuffed parameters (after the instruction byte)."""

    id: int
    instruction: int
    params: bytes
    wire_bytes: int  # length on the wire, header, stuffing and CRC included
    crc_ok: bool = True


class PacketReader:
    """Splits a byte stream into packets, resynchronising on the header after garbage.

    A frame whose CRC fails is reported (``crc_ok=False``, so the addressed servo can answer
    CRC Error) unless another header starts inside it: then it was a packet cut short by the
    next one, and reading resumes at that header.
    """

    def __init__(self) -> None:
        self._buf = bytearray()

    @property
    def pending_bytes(self) -> int:
        return len(self._buf)

    def clear(self) -> None:
        self._buf.clear()

    def feed(self, data: bytes) -> list[Packet]:
        buf, out = self._buf, []
        buf += data
        while True:
            start = buf.find(HEADER)
            if start < 0:
                del buf[:-3]  # keep a possible partial header
                return out
            del buf[:start]
            if len(buf) < 7:
                return out
            length = buf[5] | buf[6] << 8
            if not 3 <= length <= MAX_PACKET_LENGTH:
                del buf[:1]
                continue
            total = 7 + length
            if len(buf) < total:
                return out
            frame = bytes(buf[:total])
            if crc16(frame[:-2]) != int.from_bytes(frame[-2:], "little"):
                inner = frame.find(HEADER, 1)
                if inner > 0:
                    del buf[:inner]
                    continue
                out.append(Packet(frame[4], frame[7], b"", total, crc_ok=False))
            else:
                body = unstuff(frame[7:-2])
                out.append(Packet(frame[4], body[0], body[1:], total))
            del buf[:total]


# -- configuration, faults and observed state ------------------------------------------------

@dataclass(frozen=True)
class ServoSpec:
    """One servo on the emulated bus."""

    id: int
    model: str = "XL430-W250"
    firmware: int | None = None  # None: the model's usual firmware (tables.MODELS)
    position_ticks: int = 2048  # where the horn sits at power-on


@dataclass(frozen=True)
class ServoPhysics:
    """The emulated servo's physical behaviour (plausible X430 figures, not measurements)."""

    ambient_c: float = 28.0
    start_temperature_c: float = 30.0
    holding_heat_c: float = 2.0  # steady rise above ambient with torque on and no load
    full_load_heat_c: float = 55.0  # steady rise at 100 % load (scales with load squared)
    thermal_time_constant_s: float = 90.0
    input_voltage_v: float = 12.0
    motion_load_fraction: float = 0.2  # load while running at no-load speed against nothing
    overload_after_s: float = 2.0  # |load| >= 100 % for this long -> Overload error
    reboot_s: float = 0.1  # a rebooting servo hears nothing for this long
    step_s: float = 0.001  # motion integration step while accelerating


class Fault(enum.Enum):
    """A reply fault, injected on demand (``EmulatedBus.inject``) or by rate (``FaultRates``)."""

    DROP = "drop"  # no reply at all: the SDK reports COMM_RX_TIMEOUT
    CORRUPT = "corrupt"  # the reply's CRC is wrong: COMM_RX_CORRUPT
    TRUNCATE = "truncate"  # the reply stops halfway: COMM_RX_CORRUPT after the SDK's timeout
    LATE = "late"  # held back, then sent just ahead of the next reply: a timeout, then a stale reply read first


@dataclass(frozen=True)
class FaultRates:
    """Faults drawn from the bus's seeded generator."""

    drop: float = 0.0  # probability per reply
    corrupt: float = 0.0  # probability per reply
    truncate: float = 0.0  # probability per reply
    vanish_per_s: float = 0.0  # per servo: how often it drops off the bus
    vanish_s: float = 1.0  # how long it stays away


@dataclass(frozen=True)
class ServoState:
    """A snapshot of one emulated servo, in physical units."""

    id: int
    model: str
    position_ticks: int
    goal_ticks: int
    velocity_ticks_s: float
    torque_enabled: bool
    hardware_error: HardwareError
    temperature_c: float
    load_fraction: float  # signed, 1.0 = the servo's maximum output
    input_voltage_v: float
    moving: bool
    present: bool  # False while vanished or rebooting


@dataclass(frozen=True)
class WireRecord:
    direction: str  # "request" (to the servos) or "reply" (from them)
    data: bytes


# -- one servo -------------------------------------------------------------------------------

_VELOCITY_TICKS_S_PER_UNIT = tables.VELOCITY_RPM_PER_UNIT * tables.TICKS_PER_REV / 60.0
_ACCEL_TICKS_S2_PER_UNIT = tables.ACCELERATION_RPM2_PER_UNIT * tables.TICKS_PER_REV / 3600.0
_POSITION_MODES = (OperatingMode.POSITION, OperatingMode.EXTENDED_POSITION, OperatingMode.CURRENT_BASED_POSITION)
_READ_INSTRUCTIONS = (Instruction.PING, Instruction.READ, Instruction.SYNC_READ, Instruction.FAST_SYNC_READ,
                      Instruction.BULK_READ, Instruction.FAST_BULK_READ)
_INT32 = (-(2**31), 2**31 - 1)


class _Servo:
    """One emulated servo: its control table bytes and its physical state."""

    def __init__(self, spec: ServoSpec, physics: ServoPhysics, baud_value: int, return_delay_value: int) -> None:
        self.spec = tables.model_spec(spec.model)
        self.table = tables.control_table(spec.model)
        self.physics = physics
        self.firmware = spec.firmware if spec.firmware is not None else self.spec.firmware
        self.mem = bytearray(self.table.size_bytes)
        self._slots = {i.name: (i.address, i.size, i.name in SIGNED) for i in self.table.items.values()}
        self.position = float(spec.position_ticks)  # Present Position frame (Homing Offset included)
        self.velocity = 0.0  # ticks/s
        self.load = 0.0  # fraction of maximum output, signed
        self.external_load = 0.0
        self.temperature_c = physics.start_temperature_c
        self.voltage_v = physics.input_voltage_v
        self.overload_s = 0.0
        self.deaf_until_s = -math.inf
        self.faults: deque[Fault] = deque()
        self.registered: tuple[int, bytes] | None = None
        self.last_instruction_s = 0.0
        self._reset_eeprom(keep_id=False, keep_baud=False)
        self.set("ID", spec.id)
        self.set("Baud Rate", baud_value)
        self.set("Return Delay Time", return_delay_value)
        self._reset_ram()
        self.publish(0.0)

    # -- raw table access -------------------------------------------------
    def has(self, name: str) -> bool:
        return name in self._slots

    def get(self, name: str) -> int:
        address, size, signed = self._slots[name]
        return int.from_bytes(self.mem[address:address + size], "little", signed=signed)

    def set(self, name: str, value: float) -> None:
        address, size, signed = self._slots[name]
        bits = 8 * size
        lo, hi = (-(1 << bits - 1), (1 << bits - 1) - 1) if signed else (0, (1 << bits) - 1)
        self.mem[address:address + size] = min(max(int(round(value)), lo), hi).to_bytes(size, "little",
                                                                                       signed=signed)

    @property
    def id(self) -> int:
        return self.mem[self._slots["ID"][0]]

    @property
    def torque_on(self) -> bool:
        return self.mem[self._slots["Torque Enable"][0]] == 1

    @property
    def hardware_error(self) -> HardwareError:
        return HardwareError(self.get("Hardware Error Status"))

    @property
    def return_delay_s(self) -> float:
        return self.get("Return Delay Time") * tables.RETURN_DELAY_S_PER_UNIT

    def error_byte(self, error: StatusError) -> int:
        return int(error) | (ALERT_BIT if self.get("Hardware Error Status") else 0)

    def hears(self, now_s: float, line_baud_bps: int | None) -> bool:
        """Whether this servo receives packets now: present, speaking Protocol 2.0, at the line's baud."""
        return (now_s >= self.deaf_until_s and self.get("Protocol Type") == 2
                and (line_baud_bps is None or BAUD_RATE_BPS.get(self.get("Baud Rate")) == line_baud_bps))

    def answers(self, instruction: int) -> bool:
        """Status Return Level: 0 answers ping only, 1 ping and reads, 2 everything."""
        level = self.get("Status Return Level")
        return level >= 2 or instruction == Instruction.PING or (level == 1 and instruction in _READ_INSTRUCTIONS)

    # -- instructions -----------------------------------------------------
    def read(self, address: int, length: int) -> tuple[StatusError, bytes]:
        if length == 0:
            return StatusError.DATA_LENGTH, b""
        if address + length > len(self.mem):
            return StatusError.ACCESS, b""
        return StatusError.NONE, bytes(self.mem[address:address + length])

    def write(self, address: int, data: bytes) -> StatusError:
        """Write ``data`` at ``address`` as a Write instruction would, or refuse it whole."""
        end = address + len(data)
        if not data:
            return StatusError.DATA_LENGTH
        if end > len(self.mem):
            return StatusError.ACCESS
        items = self.table.covering(address, len(data))
        covered = {a for i in items for a in range(i.address, i.end)}
        if any(a not in covered for a in range(address, end)) or any(i.name in READ_ONLY for i in items):
            return StatusError.ACCESS  # an undefined or a read-only address
        if address < EEPROM_END and self.torque_on:
            return StatusError.ACCESS  # EEPROM is locked while torque is on
        staged = bytearray(self.mem)
        staged[address:end] = data
        values = {i.name: int.from_bytes(staged[i.address:i.end], "little", signed=i.name in SIGNED) for i in items}
        for name, value in values.items():
            if (error := self._check(name, value)) != StatusError.NONE:
                return error
        before = {name: self.get(name) for name in values}
        self.mem[address:end] = data
        self._after_write(values, before)
        return StatusError.NONE

    def _check(self, name: str, value: int) -> StatusError:
        watchdog_tripped = self.get("Bus Watchdog") == tables.BUS_WATCHDOG_TRIPPED
        if name in self.spec.ranges:
            lo, hi = self.spec.ranges[name]
            if not lo <= value <= hi:
                return StatusError.DATA_RANGE
        if name == "Operating Mode" and value not in self.spec.operating_modes:
            return StatusError.DATA_RANGE
        if name in ("Goal Position", "Goal Velocity", "Goal PWM", "Goal Current") and watchdog_tripped:
            return StatusError.DATA_RANGE  # goals are refused until Bus Watchdog is written 0
        mode = self.get("Operating Mode")
        if name == "Goal Position" and mode != OperatingMode.POSITION \
                and abs(value) > tables.EXTENDED_POSITION_TICKS:
            return StatusError.DATA_RANGE
        limits = {"Goal Velocity": "Velocity Limit", "Goal PWM": "PWM Limit", "Goal Current": "Current Limit"}
        if name in limits and self.has(limits[name]) and abs(value) > self.get(limits[name]):
            return StatusError.DATA_LIMIT
        return StatusError.NONE

    def _after_write(self, values: dict[str, int], before: dict[str, int]) -> None:
        if "Homing Offset" in values:
            self.position += values["Homing Offset"] - before["Homing Offset"]
        if "Goal Position" in values and self.get("Operating Mode") == OperatingMode.POSITION:
            self.set("Goal Position", min(max(values["Goal Position"], self.get("Min Position Limit")),
                                          self.get("Max Position Limit")))
        if "Torque Enable" in values and values["Torque Enable"] != before["Torque Enable"]:
            if values["Torque Enable"] and self.hardware_error & self.get("Shutdown"):
                self.set("Torque Enable", 0)  # a latched shutdown error keeps torque off until reboot
            elif values["Torque Enable"]:
                self.set("Goal Position", self.position)  # hold where it is: no jump on torque on
            self.velocity = 0.0
        if "Operating Mode" in values:
            self.velocity = 0.0

    def register(self, address: int, data: bytes) -> StatusError:
        if not data:
            return StatusError.DATA_LENGTH
        if address + len(data) > len(self.mem):
            return StatusError.ACCESS
        self.registered = (address, data)
        self.set("Registered Instruction", 1)
        return StatusError.NONE

    def action(self) -> StatusError:
        if self.registered is None:
            return StatusError.NONE
        address, data = self.registered
        self.registered = None
        self.set("Registered Instruction", 0)
        return self.write(address, data)

    def reboot(self, now_s: float) -> None:
        """What a power cycle does: RAM back to defaults (errors cleared, torque off), then deaf a moment."""
        self._reset_ram()
        self.velocity = self.load = self.overload_s = 0.0
        self.deaf_until_s = now_s + self.physics.reboot_s
        self.publish(now_s)

    def factory_reset(self, option: int, now_s: float) -> StatusError:
        if option not in tuple(tables.FactoryReset):
            return StatusError.DATA_RANGE
        self._reset_eeprom(keep_id=option != tables.FactoryReset.ALL,
                           keep_baud=option == tables.FactoryReset.KEEP_ID_AND_BAUD)
        self.reboot(now_s)
        return StatusError.NONE

    def _reset_eeprom(self, keep_id: bool, keep_baud: bool) -> None:
        kept = {name: self.get(name) for name, keep in (("ID", keep_id), ("Baud Rate", keep_baud)) if keep}
        for item in self.table.items.values():
            if item.address < EEPROM_END:
                self.set(item.name, self.spec.defaults.get(item.name, 0))
        self.set("Model Number", self.table.model_number)
        self.set("Firmware Version", self.firmware)
        for name, value in kept.items():
            self.set(name, value)

    def _reset_ram(self) -> None:
        for item in self.table.items.values():
            if item.address >= EEPROM_END and item.name not in READ_ONLY:
                self.set(item.name, self.spec.defaults.get(item.name, 0))
        self.set("Hardware Error Status", 0)
        self.set("Registered Instruction", 0)
        self.registered = None
        self.set("Goal Position", self.position)

    # -- faults -----------------------------------------------------------
    def raise_error(self, error: HardwareError) -> None:
        self.set("Hardware Error Status", self.hardware_error | error)
        if error & self.get("Shutdown"):
            self.set("Torque Enable", 0)
            self.velocity = 0.0

    # -- physics ----------------------------------------------------------
    def advance(self, dt_s: float, now_s: float) -> None:
        """Move time on by dt_s, ending at now_s (the emulator clock), then publish the present values."""
        t_s = now_s - dt_s
        while dt_s > 1e-12:
            chunk = min(dt_s, 0.25)
            deadline = self._watchdog_deadline_s()
            if t_s < deadline < t_s + chunk:
                chunk = deadline - t_s
            self._move(chunk)
            self._heat(chunk)
            t_s += chunk
            dt_s -= chunk
            if t_s >= self._watchdog_deadline_s():
                self.set("Bus Watchdog", tables.BUS_WATCHDOG_TRIPPED)  # stop where it is
                self.set("Goal Position", self.position)
                self.set("Goal Velocity", 0)
                self.velocity = 0.0
            self._check_alarms()
        self._check_alarms()
        self.publish(now_s)

    def _watchdog_deadline_s(self) -> float:
        period = self.get("Bus Watchdog")
        if not self.torque_on or not 0 < period < tables.BUS_WATCHDOG_TRIPPED:
            return math.inf
        return self.last_instruction_s + period * tables.BUS_WATCHDOG_S_PER_UNIT

    def _speed_limits(self) -> tuple[float, float]:
        """(maximum speed ticks/s, acceleration ticks/s^2; inf when Profile Acceleration is 0)."""
        no_load = self.spec.no_load_speed_rpm * self.voltage_v / 12.0 * tables.TICKS_PER_REV / 60.0
        limit = self.get("Velocity Limit") * _VELOCITY_TICKS_S_PER_UNIT or no_load
        profile = self.get("Profile Velocity") * _VELOCITY_TICKS_S_PER_UNIT
        v_max = min(profile or limit, limit, no_load)
        accel = self.get("Profile Acceleration") * _ACCEL_TICKS_S2_PER_UNIT
        return v_max, accel or math.inf

    def _move(self, dt_s: float) -> None:
        mode = self.get("Operating Mode")
        if not self.torque_on or mode not in (*_POSITION_MODES, OperatingMode.VELOCITY):
            self.velocity = 0.0
            return
        v_max, accel = self._speed_limits()
        if mode == OperatingMode.VELOCITY:
            target = max(-v_max, min(v_max, self.get("Goal Velocity") * _VELOCITY_TICKS_S_PER_UNIT))
            dv = target - self.velocity
            t_ramp = abs(dv) / accel if accel < math.inf else 0.0
            if t_ramp >= dt_s:
                v_end = self.velocity + math.copysign(accel * dt_s, dv)
                self.position += (self.velocity + v_end) / 2 * dt_s
                self.velocity = v_end
            else:
                self.position += (self.velocity + target) / 2 * t_ramp + target * (dt_s - t_ramp)
                self.velocity = target
            return
        goal = float(self.get("Goal Position"))
        if accel == math.inf:  # rectangular profile: exact in one step
            err = goal - self.position
            if abs(err) <= v_max * dt_s:
                self.position, self.velocity = goal, 0.0
            else:
                self.velocity = math.copysign(v_max, err)
                self.position += self.velocity * dt_s
            return
        h = self.physics.step_s  # trapezoidal profile: integrate, braking on sqrt(2 a |err|)
        while dt_s > 1e-12 and (self.position != goal or self.velocity != 0.0):
            step = min(h, dt_s)
            dt_s -= step
            err = goal - self.position
            v_des = math.copysign(min(v_max, math.sqrt(2 * accel * abs(err))), err)
            self.velocity += max(-accel * step, min(accel * step, v_des - self.velocity))
            moved = self.position + self.velocity * step
            if (goal - moved) * err <= 0:  # reached or crossed the goal this step
                self.position, self.velocity = goal, 0.0
            else:
                self.position = moved

    def _heat(self, dt_s: float) -> None:
        p = self.physics
        if self.torque_on:
            no_load = self.spec.no_load_speed_rpm * tables.TICKS_PER_REV / 60.0
            self.load = self.external_load + p.motion_load_fraction * self.velocity / no_load
        else:
            self.load = 0.0
        steady = p.ambient_c + (p.holding_heat_c if self.torque_on else 0.0) + p.full_load_heat_c * self.load**2
        self.temperature_c = steady + (self.temperature_c - steady) * math.exp(-dt_s / p.thermal_time_constant_s)
        self.overload_s = self.overload_s + dt_s if self.torque_on and abs(self.load) >= 1.0 else 0.0
        if self.overload_s >= p.overload_after_s:
            self.raise_error(HardwareError.OVERLOAD)

    def _check_alarms(self) -> None:
        if self.temperature_c > self.get("Temperature Limit"):
            self.raise_error(HardwareError.OVERHEATING)
        volts_lo = self.get("Min Voltage Limit") * tables.VOLTAGE_V_PER_UNIT
        volts_hi = self.get("Max Voltage Limit") * tables.VOLTAGE_V_PER_UNIT
        if not volts_lo <= self.voltage_v <= volts_hi:
            self.raise_error(HardwareError.INPUT_VOLTAGE)

    def publish(self, now_s: float) -> None:
        """Write the physical state into the read-only items of the control table."""
        velocity_units = self.velocity / _VELOCITY_TICKS_S_PER_UNIT
        self.set("Present Position", min(max(self.position, _INT32[0]), _INT32[1]))
        self.set("Present Velocity", velocity_units)
        self.set("Velocity Trajectory", velocity_units)
        self.set("Position Trajectory", min(max(self.position, _INT32[0]), _INT32[1]))
        load = max(-1.0, min(1.0, self.load))
        if self.has("Present Load"):
            self.set("Present Load", load / tables.LOAD_FRACTION_PER_UNIT)
        if self.has("Present Current"):
            self.set("Present Current", load * self.spec.stall_current_a / tables.CURRENT_A_PER_UNIT)
        no_load = self.spec.no_load_speed_rpm * tables.TICKS_PER_REV / 60.0
        self.set("Present PWM", max(-1.0, min(1.0, self.velocity / no_load + load)) * tables.PWM_MAX)
        self.set("Present Temperature", self.temperature_c)
        self.set("Present Input Voltage", self.voltage_v / tables.VOLTAGE_V_PER_UNIT)
        self.set("Realtime Tick", int(now_s * 1000) % 32768)
        self.set("Moving", abs(round(velocity_units)) > self.get("Moving Threshold"))
        profiling = self.torque_on and (self.position != self.get("Goal Position") or self.velocity != 0.0)
        in_position = abs(self.get("Goal Position") - self.position) <= 1
        shape = (0 if not self.get("Profile Velocity") else 1 if not self.get("Profile Acceleration") else 3)
        self.set("Moving Status", in_position | profiling << 1 | shape << 4)

    def state(self) -> ServoState:
        return ServoState(self.id, self.table.model_name, self.get("Present Position"), self.get("Goal Position"),
                          self.velocity, self.torque_on, self.hardware_error, self.temperature_c, self.load,
                          self.voltage_v, bool(self.get("Moving")), present=True)


# -- the bus ---------------------------------------------------------------------------------

_TERMIOS_BPS = {getattr(termios, name): int(name[1:]) for name in dir(termios)
                if name.startswith("B") and name[1:].isdigit()}
_STALE_S = 0.01  # a partial packet with no byte for this long is discarded (the next one starts afresh)


@dataclass
class _Reply:
    delay_s: float  # the sender's Return Delay Time
    data: bytes
    late: bool = False  # Fault.LATE: held back until the next reply


@dataclass
class _Segment:
    servo: _Servo
    error: int
    data: bytes
    fault: Fault | None = None


class EmulatedBus:
    """A chain of emulated servos behind a pseudo-terminal; ``port`` is the path the SDK opens.

    Construct (no I/O), ``start`` (or ``with``), use, ``stop``. All methods are thread-safe.
    ``baud`` is the Baud Rate every servo is set to (factory: 57600); ``return_delay_us`` their
    Return Delay Time (factory: 500 us). With ``realtime=False`` servo time moves only by
    ``advance``, so a test can step physics exactly.
    """

    def __init__(self, servos: Sequence[ServoSpec], *, baud: int = 57_600, return_delay_us: int = 500,
                 wire_time: bool = False, faults: FaultRates = FaultRates(), seed: int = 0,
                 realtime: bool = True, physics: ServoPhysics = ServoPhysics()) -> None:
        bauds = {bps: value for value, bps in BAUD_RATE_BPS.items()}
        if baud not in bauds:
            raise BusError(f"baud {baud} is not a Dynamixel baud rate; choose one of: "
                           f"{', '.join(str(b) for b in bauds)}")
        if not (0 <= return_delay_us <= 508 and return_delay_us % 2 == 0):
            raise BusError(f"return delay {return_delay_us} us: expected an even number of microseconds, 0..508")
        ids = [s.id for s in servos]
        if not servos or len(set(ids)) != len(ids) or not all(0 <= i <= MAX_ID for i in ids):
            raise BusError(f"servo IDs must be distinct integers in 0..{MAX_ID}, got {ids}")
        self.baud_bps = baud
        self.wire_time = wire_time
        self.realtime = realtime
        self.fault_rates = faults
        self._servos = [_Servo(s, physics, bauds[baud], return_delay_us // 2) for s in servos]
        self._rng = np.random.default_rng(seed)
        self._lock = threading.RLock()
        self._reader = PacketReader()
        self._t0 = time.perf_counter()
        self._t_s = 0.0  # emulator clock, s since construction
        self._bus_free_s = 0.0  # perf_counter time the last reply's last byte left the wire
        self._last_rx_s = 0.0
        self._late: list[bytes] = []  # Fault.LATE replies waiting for the next reply (serving thread only)
        self._capture: list[WireRecord] | None = None
        self._thread: threading.Thread | None = None
        self._stopping = False
        self._fds: list[int] = []
        self.counters: Counter[str] = Counter()  # requests, replies, crc_errors, faults injected, ...
        self.port = ""

    # -- lifecycle --------------------------------------------------------
    def start(self) -> EmulatedBus:
        """Open the pseudo-terminal and serve it from a background thread. Returns self."""
        if self._thread is not None:
            return self
        try:
            self._master, self._slave = os.openpty()
        except OSError as exc:
            raise BusError(f"cannot open a pseudo-terminal: {exc.strerror}") from None
        tty.setraw(self._slave, termios.TCSANOW)  # no byte translated, no echo
        os.set_blocking(self._master, False)
        self._wake_r, self._wake_w = os.pipe()
        self._fds = [self._master, self._slave, self._wake_r, self._wake_w]
        self.port = os.ttyname(self._slave)
        self._stopping = False
        self._thread = threading.Thread(target=self._serve, name=f"emulated-bus {self.port}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and close the pseudo-terminal (the port path disappears). Safe to call twice."""
        if self._thread is None:
            return
        self._stopping = True
        os.write(self._wake_w, b"x")
        self._thread.join(timeout=5.0)
        self._thread = None
        for fd in self._fds:
            os.close(fd)
        self._fds = []

    def __enter__(self) -> EmulatedBus:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- inspection and pokes (for tests and tools) ------------------------
    @property
    def ids(self) -> list[int]:
        with self._lock:
            return sorted(s.id for s in self._servos)

    def state(self, servo_id: int) -> ServoState:
        with self._lock:
            servo = self._find(servo_id)
            now = self._sync()
            return dataclasses.replace(servo.state(), present=now >= servo.deaf_until_s)

    def read_item(self, servo_id: int, name: str) -> int:
        """A control table item's raw value (signed items sign-extended)."""
        with self._lock:
            servo = self._find(servo_id)
            self._sync()
            self._item(servo, name)
            return servo.get(name)

    def write_item(self, servo_id: int, name: str, value: int) -> None:
        """Poke an item, bypassing access rules; Present Position moves the horn there. (Temperature,
        voltage and hardware errors have their own calls, which also raise the alarms that follow.)"""
        with self._lock:
            servo = self._find(servo_id)
            now = self._sync()
            self._item(servo, name)
            if name == "Present Position":
                servo.position = float(value)
            else:
                servo.set(name, value)
            servo.publish(now)

    def set_external_load(self, servo_id: int, fraction: float) -> None:
        """Something pushes on the horn: ``fraction`` of the maximum output, signed. Heats the servo;
        at 1.0 or more for ``ServoPhysics.overload_after_s`` it raises Overload."""
        with self._lock:
            self._sync()
            self._find(servo_id).external_load = fraction

    def set_temperature(self, servo_id: int, temperature_c: float) -> None:
        self._set_condition(servo_id, temperature_c=temperature_c)

    def set_input_voltage(self, servo_id: int, voltage_v: float) -> None:
        self._set_condition(servo_id, voltage_v=voltage_v)

    def _set_condition(self, servo_id: int, **values: float) -> None:
        """Change a servo's physical condition now; its alarms follow at once."""
        with self._lock:
            servo = self._find(servo_id)
            now = self._sync()
            for name, value in values.items():
                setattr(servo, name, value)
            servo.advance(0.0, now)

    def raise_hardware_error(self, servo_id: int, error: HardwareError) -> None:
        """Latch hardware error bits now, as the servo would (torque off for bits in Shutdown)."""
        with self._lock:
            servo = self._find(servo_id)
            now = self._sync()
            servo.raise_error(error)
            servo.publish(now)

    def inject(self, servo_id: int, fault: Fault, count: int = 1) -> None:
        """Apply ``fault`` to this servo's next ``count`` replies."""
        with self._lock:
            self._find(servo_id).faults.extend([fault] * count)

    def vanish(self, servo_id: int, duration_s: float | None = None) -> None:
        """Take the servo off the bus (it hears and answers nothing) for duration_s, or until ``reappear``."""
        with self._lock:
            now = self._sync()
            self._find(servo_id).deaf_until_s = math.inf if duration_s is None else now + duration_s

    def reappear(self, servo_id: int) -> None:
        with self._lock:
            self._find(servo_id).deaf_until_s = -math.inf

    def advance(self, dt_s: float) -> None:
        """Move the manual clock on by dt_s (``realtime=False`` only)."""
        if self.realtime:
            raise BusError("advance() steps the manual clock; this bus follows the wall clock (realtime=True)")
        if dt_s < 0:
            raise BusError(f"advance() needs dt_s >= 0, got {dt_s}")
        with self._lock:
            self._step(dt_s)

    @contextmanager
    def capture(self) -> Iterator[list[WireRecord]]:
        """Record every chunk of bytes on the wire, both directions, while the block runs."""
        log: list[WireRecord] = []
        with self._lock:
            self._capture = log
        try:
            yield log
        finally:
            with self._lock:
                self._capture = None

    def _find(self, servo_id: int) -> _Servo:
        for servo in self._servos:
            if servo.id == servo_id:
                return servo
        raise BusError(f"no emulated servo has ID {servo_id}; IDs: {', '.join(map(str, self.ids))}")

    @staticmethod
    def _item(servo: _Servo, name: str) -> None:
        if not servo.has(name):
            servo.table[name]  # raises BusError listing the items

    # -- clock --------------------------------------------------------------
    def _sync(self) -> float:
        """Bring every servo up to the emulator clock; returns it (s)."""
        if self.realtime:
            self._step(time.perf_counter() - self._t0 - self._t_s)
        return self._t_s

    def _step(self, dt_s: float) -> None:
        self._t_s += dt_s
        rates = self.fault_rates
        for servo in self._servos:
            if rates.vanish_per_s > 0 and dt_s > 0 and self._t_s >= servo.deaf_until_s \
                    and self._rng.random() < -math.expm1(-rates.vanish_per_s * dt_s):
                servo.deaf_until_s = self._t_s + rates.vanish_s
                self.counters["vanished"] += 1
            servo.advance(dt_s, self._t_s)

    # -- serving the pty -------------------------------------------------------
    def _serve(self) -> None:
        selector = selectors.DefaultSelector()
        selector.register(self._master, selectors.EVENT_READ)
        selector.register(self._wake_r, selectors.EVENT_READ)
        try:
            while not self._stopping:
                events = selector.select(timeout=_STALE_S if self._reader.pending_bytes else None)
                if self._stopping:
                    return
                if not events:
                    if time.perf_counter() - self._last_rx_s >= _STALE_S:
                        self._reader.clear()
                    continue
                try:
                    data = os.read(self._master, 65536)
                except (BlockingIOError, InterruptedError):
                    continue
                except OSError:  # no process holds the slave open; ours always does, so a real error
                    return
                seen_s = time.perf_counter()
                if self._reader.pending_bytes and seen_s - self._last_rx_s >= _STALE_S:
                    self._reader.clear()
                self._last_rx_s = seen_s
                if self._capture is not None:
                    self._capture.append(WireRecord("request", data))
                for packet in self._reader.feed(data):
                    self._handle(packet, seen_s)
        finally:
            selector.close()

    def _line_baud_bps(self) -> int | None:
        """The baud rate the client set on the port (None when it is not a standard one)."""
        try:
            return _TERMIOS_BPS.get(termios.tcgetattr(self._slave)[4])
        except termios.error:
            return None

    def _handle(self, packet: Packet, seen_s: float) -> None:
        line_bps = self._line_baud_bps()
        wire_s_per_byte = BITS_PER_BYTE / (line_bps or self.baud_bps)
        t_s = max(seen_s, self._bus_free_s) + packet.wire_bytes * wire_s_per_byte
        with self._lock:
            self.counters["requests"] += 1
            replies = self._execute(packet, self._sync(), line_bps)
        if any(not r.late for r in replies):  # late replies go out just ahead of the next answer, read first
            late, self._late = self._late, []
            for data in late:
                self._send(data)
        for reply in replies:
            if reply.late:
                self._late.append(reply.data)
                continue
            if self.wire_time:
                t_s += reply.delay_s + len(reply.data) * wire_s_per_byte
                _sleep_until(t_s)
            self._send(reply.data)
        self._bus_free_s = t_s if self.wire_time else 0.0

    def _send(self, data: bytes) -> None:
        if self._capture is not None:
            self._capture.append(WireRecord("reply", data))
        self.counters["replies"] += 1
        while data:
            try:
                data = data[os.write(self._master, data):]
            except BlockingIOError:  # nobody reads the port and its buffer is full: the bytes are lost
                self.counters["reply_bytes_lost"] += len(data)
                return

    # -- instructions -------------------------------------------------------------
    def _execute(self, packet: Packet, now_s: float, line_bps: int | None) -> list[_Reply]:
        hearing = [s for s in self._servos if s.hears(now_s, line_bps)]
        for servo in hearing:
            servo.last_instruction_s = now_s
        if not packet.crc_ok:
            self.counters["crc_errors"] += 1
            addressed = [s for s in hearing if s.id == packet.id and s.answers(Instruction.WRITE)]
            return [self._reply(s, status_packet(s.id, s.error_byte(StatusError.CRC))) for s in addressed[:1]]
        if packet.id == BROADCAST_ID:
            return self._broadcast(packet, hearing, now_s)
        targets = [s for s in hearing if s.id == packet.id]
        if not targets:
            return []
        replies = self._unicast(targets[0], packet, now_s)
        if len(targets) > 1 and replies:  # two servos with one ID answer at once: the line garbles
            replies[0].data = _corrupted(replies[0].data)
        return replies

    def _unicast(self, servo: _Servo, packet: Packet, now_s: float) -> list[_Reply]:
        ins, p, sid = packet.instruction, packet.params, servo.id
        answering = servo.answers(ins)  # decided before a write can change Status Return Level
        params = b""
        after: Callable[[], object] | None = None  # what happens once the reply is out (reboot, reset)
        if ins == Instruction.PING:
            error, params = StatusError.NONE, self._ping_params(servo)
        elif ins == Instruction.READ:
            if len(p) != 4:
                error = StatusError.DATA_LENGTH
            else:
                error, params = servo.read(_u16(p, 0), _u16(p, 2))
        elif ins in (Instruction.WRITE, Instruction.REG_WRITE):
            if len(p) < 3:
                error = StatusError.DATA_LENGTH
            elif ins == Instruction.WRITE:
                error = servo.write(_u16(p, 0), p[2:])
            else:
                error = servo.register(_u16(p, 0), p[2:])
        elif ins == Instruction.ACTION:
            error = servo.action()
        elif ins == Instruction.REBOOT:
            error, after = StatusError.NONE, lambda: servo.reboot(now_s)
        elif ins == Instruction.FACTORY_RESET:
            option = p[0] if len(p) == 1 else -1
            error = StatusError.NONE if option in tuple(tables.FactoryReset) else StatusError.DATA_RANGE
            if error == StatusError.NONE:
                after = lambda: servo.factory_reset(option, now_s)
        else:
            error = StatusError.INSTRUCTION
        replies = [self._reply(servo, status_packet(sid, servo.error_byte(error), params))] if answering else []
        if after is not None:
            after()
        return [r for r in replies if r.data]

    def _broadcast(self, packet: Packet, hearing: list[_Servo], now_s: float) -> list[_Reply]:
        ins, p = packet.instruction, packet.params
        by_id = {}
        for servo in hearing:
            by_id.setdefault(servo.id, servo)
        if ins == Instruction.PING:
            return [r for s in sorted(hearing, key=lambda s: s.id)
                    if (r := self._reply(s, status_packet(s.id, s.error_byte(StatusError.NONE),
                                                          self._ping_params(s)))).data]
        if ins in (Instruction.WRITE, Instruction.REG_WRITE) and len(p) >= 3:
            for servo in hearing:
                (servo.write if ins == Instruction.WRITE else servo.register)(_u16(p, 0), p[2:])
        elif ins == Instruction.ACTION:
            for servo in hearing:
                servo.action()
        elif ins == Instruction.REBOOT:
            for servo in hearing:
                servo.reboot(now_s)
        elif ins == Instruction.FACTORY_RESET and len(p) == 1:
            for servo in hearing:
                servo.factory_reset(p[0], now_s)
        elif ins == Instruction.SYNC_WRITE and len(p) >= 4:
            address, length = _u16(p, 0), _u16(p, 2)
            for i in range(4, len(p) - length, 1 + length):
                if (servo := by_id.get(p[i])) is not None:
                    servo.write(address, p[i + 1:i + 1 + length])
        elif ins == Instruction.BULK_WRITE:
            i = 0
            while i + 5 <= len(p):
                length = _u16(p, i + 3)
                if (servo := by_id.get(p[i])) is not None:
                    servo.write(_u16(p, i + 1), p[i + 5:i + 5 + length])
                i += 5 + length
        elif ins in (Instruction.SYNC_READ, Instruction.FAST_SYNC_READ) and len(p) >= 5:
            requests = [(sid, _u16(p, 0), _u16(p, 2)) for sid in p[4:]]
            return self._reads(ins, requests, by_id)
        elif ins in (Instruction.BULK_READ, Instruction.FAST_BULK_READ) and len(p) >= 5 and len(p) % 5 == 0:
            requests = [(p[i], _u16(p, i + 1), _u16(p, i + 3)) for i in range(0, len(p), 5)]
            return self._reads(ins, requests, by_id)
        return []

    def _reads(self, ins: int, requests: list[tuple[int, int, int]], by_id: dict[int, _Servo]) -> list[_Reply]:
        """Sync/Bulk Read: one status packet per servo, in request order. Fast variants: one combined packet."""
        if ins in (Instruction.SYNC_READ, Instruction.BULK_READ):
            replies = []
            for sid, address, length in requests:
                servo = by_id.get(sid)
                if servo is not None and servo.answers(ins):
                    error, data = servo.read(address, length)
                    if (reply := self._reply(servo, status_packet(sid, servo.error_byte(error), data))).data:
                        replies.append(reply)
            return replies
        segments: list[_Segment] = []
        for sid, address, length in requests:
            servo = by_id.get(sid)
            if servo is None or not servo.answers(ins) or servo.firmware < tables.FAST_SYNC_READ_MIN_FIRMWARE:
                break  # nobody fills this slot: the combined packet stops here
            error, data = servo.read(address, length)
            segment = _Segment(servo, servo.error_byte(error), data.ljust(length, b"\0"), self._fault(servo))
            if segment.fault == Fault.DROP:
                break
            segments.append(segment)
            if segment.fault == Fault.TRUNCATE:
                break
        if not segments:
            return []
        return [_Reply(segments[0].servo.return_delay_s, _combined(segments, requests),
                       late=any(s.fault == Fault.LATE for s in segments))]

    def _ping_params(self, servo: _Servo) -> bytes:
        return servo.get("Model Number").to_bytes(2, "little") + bytes((servo.firmware,))

    def _reply(self, servo: _Servo, data: bytes) -> _Reply:
        """The servo's reply with any fault due applied (empty data: dropped)."""
        fault = self._fault(servo)
        if fault == Fault.DROP:
            data = b""
        elif fault == Fault.CORRUPT:
            data = _corrupted(data)
        elif fault == Fault.TRUNCATE:
            data = data[:len(data) // 2]
        return _Reply(servo.return_delay_s, data, late=fault == Fault.LATE)

    def _fault(self, servo: _Servo) -> Fault | None:
        if servo.faults:
            fault: Fault | None = servo.faults.popleft()
        else:
            r = self.fault_rates
            if r.drop + r.corrupt + r.truncate <= 0:
                return None
            u = self._rng.random()
            fault = (Fault.DROP if u < r.drop else Fault.CORRUPT if u < r.drop + r.corrupt
                     else Fault.TRUNCATE if u < r.drop + r.corrupt + r.truncate else None)
        if fault is not None:
            self.counters[f"fault_{fault.value}"] += 1
        return fault


def _combined(segments: list[_Segment], requests: list[tuple[int, int, int]]) -> bytes:
    """One Fast Sync/Bulk Read status packet: 0x55, then per servo error, id, data, CRC; the last
    servo's CRC is the packet's. Not byte-stuffed: the first servo sends the Length before the
    others' data exist, so it cannot count their stuffing (and the SDK does not unstuff fast
    replies). Cut short, the Length still claiming every servo, when a servo was missing,
    dropped, or truncated its part."""
    length = 1 + sum(n + 4 for _, _, n in requests)  # instruction, segments, packet CRC
    frame = bytearray(HEADER + bytes((BROADCAST_ID,)) + length.to_bytes(2, "little") + bytes((Instruction.STATUS,)))
    for k, seg in enumerate(segments):
        part = bytes((seg.error, seg.servo.id)) + seg.data
        if seg.fault == Fault.TRUNCATE:
            return bytes(frame + part[:len(part) // 2])
        frame += part
        if k < len(requests) - 1:
            frame += crc16(part).to_bytes(2, "little")
    if len(segments) < len(requests):
        return bytes(frame)
    packet = bytes(frame) + crc16(frame).to_bytes(2, "little")
    return _corrupted(packet) if any(s.fault == Fault.CORRUPT for s in segments) else packet


def _corrupted(data: bytes) -> bytes:
    return data[:-1] + bytes((data[-1] ^ 0xFF,)) if data else data


def _u16(data: bytes, at: int) -> int:
    return data[at] | data[at + 1] << 8


def _sleep_until(t_s: float) -> None:
    """Sleep until perf_counter() reaches t_s: the OS sleep for most of it, a busy wait for the last 0.4 ms."""
    while (left := t_s - time.perf_counter()) > 0:
        if left > 0.0006:
            time.sleep(left - 0.0004)
