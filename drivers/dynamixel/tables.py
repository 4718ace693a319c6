"""Dynamixel Protocol 2.0 facts and X-series control tables.

Addresses and sizes come from the control tables the SDK ships
(``dynamixel_easy_sdk/control_table/*.model``), read without importing the SDK. What those
files do not say — which items are read-only, which are signed, the EEPROM boundary, value
ranges, factory defaults, unit sizes — is written here from the ROBOTIS e-manual (Protocol
2.0 and the XL430-W250 / XM430-W350 pages). Used by the bus emulator and by ``amble bus``;
the runtime never imports it.
"""

from __future__ import annotations

import enum
import importlib.util
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from runtime.base.errors import BusError

# -- Protocol 2.0 --------------------------------------------------------------------------

HEADER = b"\xff\xff\xfd\x00"  # 0xFF 0xFF 0xFD, then the reserved byte 0x00
BROADCAST_ID = 0xFE
MAX_ID = 252
SERIAL_TIMEOUT_S = 0.001  # the SDK opens ports with timeout 0 and busy-polls a whole core: set this instead
MAX_PACKET_LENGTH = 1024  # the Length field's largest value the SDK accepts (RXPACKET_MAX_LEN)
BITS_PER_BYTE = 10  # start bit, 8 data bits, stop bit: the wire time of one byte is 10 / baud


class Instruction(enum.IntEnum):
    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    FACTORY_RESET = 0x06
    REBOOT = 0x08
    CLEAR = 0x10
    STATUS = 0x55  # the instruction byte of every status (reply) packet
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83
    FAST_SYNC_READ = 0x8A
    BULK_READ = 0x92
    BULK_WRITE = 0x93
    FAST_BULK_READ = 0x9A


class StatusError(enum.IntEnum):
    """The low 7 bits of a status packet's error byte."""

    NONE = 0x00
    RESULT_FAIL = 0x01
    INSTRUCTION = 0x02
    CRC = 0x03
    DATA_RANGE = 0x04
    DATA_LENGTH = 0x05
    DATA_LIMIT = 0x06
    ACCESS = 0x07


ALERT_BIT = 0x80  # set in the error byte while Hardware Error Status is non-zero


class HardwareError(enum.IntFlag):
    """Bits of Hardware Error Status (address 70); the same bits select faults in Shutdown (63)."""

    NONE = 0
    INPUT_VOLTAGE = 1 << 0
    OVERHEATING = 1 << 2
    MOTOR_ENCODER = 1 << 3
    ELECTRICAL_SHOCK = 1 << 4
    OVERLOAD = 1 << 5


class FactoryReset(enum.IntEnum):
    """The parameter of the Factory Reset instruction: what survives it."""

    ALL = 0xFF
    KEEP_ID = 0x01
    KEEP_ID_AND_BAUD = 0x02


# -- X-series control table semantics -------------------------------------------------------

EEPROM_END = 64  # addresses below this are EEPROM: writable only while Torque Enable is 0
BAUD_RATE_BPS = {0: 9600, 1: 57_600, 2: 115_200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000, 6: 4_000_000,
                 7: 4_500_000}  # Baud Rate (address 8) value -> bits per second
TICKS_PER_REV = 4096
VELOCITY_RPM_PER_UNIT = 0.229  # Velocity Limit, Profile Velocity, Goal/Present Velocity
ACCELERATION_RPM2_PER_UNIT = 214.577  # Profile Acceleration, rev/min^2
RETURN_DELAY_S_PER_UNIT = 2e-6  # Return Delay Time
VOLTAGE_V_PER_UNIT = 0.1  # voltage limits, Present Input Voltage
LOAD_FRACTION_PER_UNIT = 0.001  # Present Load (XL430): 0.1 % of the maximum output
CURRENT_A_PER_UNIT = 0.00269  # Present Current, Current Limit (XM430)
BUS_WATCHDOG_S_PER_UNIT = 0.02
BUS_WATCHDOG_TRIPPED = 0xFF  # Bus Watchdog reads -1 after it fired, until 0 is written
PWM_MAX = 885

READ_ONLY = frozenset({
    "Model Number", "Model Information", "Firmware Version", "Registered Instruction", "Hardware Error Status",
    "Realtime Tick", "Moving", "Moving Status", "Present PWM", "Present Load", "Present Current",
    "Present Velocity", "Present Position", "Velocity Trajectory", "Position Trajectory",
    "Present Input Voltage", "Present Temperature", "Backup Ready",
})
SIGNED = frozenset({
    "Homing Offset", "Goal PWM", "Goal Current", "Goal Velocity", "Goal Position", "Present PWM", "Present Load",
    "Present Current", "Present Velocity", "Present Position", "Velocity Trajectory", "Position Trajectory",
})
EXTENDED_POSITION_TICKS = 1_048_575  # Goal Position range in extended-position modes (4, 5)


class OperatingMode(enum.IntEnum):
    CURRENT = 0
    VELOCITY = 1
    POSITION = 3
    EXTENDED_POSITION = 4
    CURRENT_BASED_POSITION = 5
    PWM = 16


@dataclass(frozen=True)
class Item:
    name: str
    address: int
    size: int  # bytes: 1, 2 or 4, little-endian

    @property
    def end(self) -> int:
        return self.address + self.size


@dataclass(frozen=True)
class ControlTable:
    """One model's control table: item addresses and sizes, as the SDK's ``.model`` file gives them."""

    model_name: str  # "XL430-W250"
    model_number: int  # 1060
    items: dict[str, Item]
    size_bytes: int  # one past the highest address any item covers

    def __getitem__(self, name: str) -> Item:
        try:
            return self.items[name]
        except KeyError:
            raise BusError(f"{self.model_name} has no control table item {name!r}; items: "
                           f"{', '.join(self.items)}") from None

    def covering(self, address: int, length: int) -> list[Item]:
        """The items that share at least one byte with [address, address + length), by address."""
        return sorted((i for i in self.items.values() if i.address < address + length and address < i.end),
                      key=lambda i: (i.address, i.name))


@dataclass(frozen=True)
class ModelSpec:
    """What the emulator needs to know about a model beyond its address map (e-manual figures)."""

    name: str
    defaults: dict[str, int]  # factory values; items not listed start at 0
    ranges: dict[str, tuple[int, int]]  # writable range of an item, in its raw units
    operating_modes: frozenset[int]
    no_load_speed_rpm: float  # at 12 V
    stall_current_a: float  # at 12 V
    firmware: int  # the firmware an emulated servo reports unless told otherwise


_COMMON_DEFAULTS = {
    "ID": 1, "Baud Rate": 1, "Return Delay Time": 250, "Drive Mode": 0, "Operating Mode": 3,
    "Secondary(Shadow) ID": 255,
    "Protocol Type": 2, "Homing Offset": 0, "Moving Threshold": 10, "PWM Limit": PWM_MAX, "Max Position Limit": 4095,
    "Min Position Limit": 0, "Shutdown": int(HardwareError.OVERHEATING | HardwareError.ELECTRICAL_SHOCK
                                             | HardwareError.OVERLOAD),
    "Torque Enable": 0, "LED": 0, "Status Return Level": 2, "Bus Watchdog": 0, "Goal PWM": PWM_MAX,
    "Profile Acceleration": 0, "Profile Velocity": 0,
}
_COMMON_RANGES = {
    "ID": (0, MAX_ID), "Baud Rate": (0, 7), "Return Delay Time": (0, 254), "Drive Mode": (0, 13),
    "Secondary(Shadow) ID": (0, 255), "Protocol Type": (1, 2), "Homing Offset": (-1_044_479, 1_044_479),
    "Moving Threshold": (0, 1023), "Temperature Limit": (0, 100), "PWM Limit": (0, PWM_MAX),
    "Velocity Limit": (0, 1023), "Max Position Limit": (0, TICKS_PER_REV - 1),
    "Min Position Limit": (0, TICKS_PER_REV - 1), "Shutdown": (0, 255), "Torque Enable": (0, 1), "LED": (0, 1),
    "Status Return Level": (0, 2), "Velocity I Gain": (0, 16383), "Velocity P Gain": (0, 16383),
    "Position D Gain": (0, 16383), "Position I Gain": (0, 16383), "Position P Gain": (0, 16383),
    "Feedforward 2nd Gain": (0, 16383), "Feedforward 1st Gain": (0, 16383), "Bus Watchdog": (0, 127),
    "Profile Acceleration": (0, 32767), "Profile Velocity": (0, 32767),
}

MODELS: dict[str, ModelSpec] = {
    "XL430-W250": ModelSpec(
        name="XL430-W250",
        defaults=_COMMON_DEFAULTS | {"Temperature Limit": 72, "Max Voltage Limit": 140, "Min Voltage Limit": 60,
                                     "Velocity Limit": 265, "Velocity I Gain": 1000, "Velocity P Gain": 100,
                                     "Position D Gain": 4000, "Position I Gain": 0, "Position P Gain": 640},
        ranges=_COMMON_RANGES | {"Max Voltage Limit": (60, 140), "Min Voltage Limit": (60, 140)},
        operating_modes=frozenset({1, 3, 4, 16}), no_load_speed_rpm=61.0, stall_current_a=1.4, firmware=46),
    "XM430-W350": ModelSpec(
        name="XM430-W350",
        defaults=_COMMON_DEFAULTS | {"Temperature Limit": 80, "Max Voltage Limit": 160, "Min Voltage Limit": 95,
                                     "Current Limit": 1193, "Goal Current": 1193, "Velocity Limit": 200,
                                     "Velocity I Gain": 1920, "Velocity P Gain": 100, "Position D Gain": 0,
                                     "Position I Gain": 0, "Position P Gain": 800},
        ranges=_COMMON_RANGES | {"Max Voltage Limit": (95, 160), "Min Voltage Limit": (95, 160),
                                 "Current Limit": (0, 1193)},
        operating_modes=frozenset({0, 1, 3, 4, 5, 16}), no_load_speed_rpm=46.0, stall_current_a=2.3, firmware=46),
}

FAST_SYNC_READ_MIN_FIRMWARE = 45  # older X-series firmware ignores Fast Sync/Bulk Read (an emulator assumption)


# -- the SDK's .model files ----------------------------------------------------------------

def _control_table_dir() -> Path:
    spec = importlib.util.find_spec("dynamixel_easy_sdk")  # locates the package without importing it
    if spec is None or not spec.submodule_search_locations:
        raise BusError("the Dynamixel SDK is not installed (pip install dynamixel-sdk==4.1.0): its control "
                       "tables are needed")
    return Path(list(spec.submodule_search_locations)[0]) / "control_table"


def canonical_model(name: str) -> str:
    """``xl430_w250`` / ``XL430-W250`` -> ``XL430-W250`` (the e-manual spelling)."""
    return name.strip().upper().replace("_", "-")


@cache
def model_numbers() -> dict[int, str]:
    """Model number -> model name for every model the SDK ships a table for (1060 -> "XL430-W250")."""
    path = _control_table_dir() / "dynamixel.model"
    out = {}
    for line in path.read_text(encoding="utf-8").splitlines()[1:]:
        parts = line.split("\t")
        if len(parts) >= 2 and parts[0].strip().isdigit():
            out[int(parts[0])] = canonical_model(parts[1].strip().removesuffix(".model"))
    return out


def model_name(number: int) -> str | None:
    """The model name for a model number, or None when the SDK has no table for it."""
    return model_numbers().get(number)


@cache
def control_table(model: str) -> ControlTable:
    """The control table of ``model`` (any model the SDK ships a ``.model`` file for).

    Raises BusError naming the known models when there is none.
    """
    name = canonical_model(model)
    by_name = {v: k for k, v in model_numbers().items()}
    if name not in by_name:
        raise BusError(f"unknown Dynamixel model {model!r}; models with a control table: "
                       f"{', '.join(sorted(by_name))}")
    path = _control_table_dir() / f"{name.lower().replace('-', '_')}.model"
    items: dict[str, Item] = {}
    section = ""
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if line.startswith("["):
            section = line
            continue
        parts = line.split("\t")
        if section == "[control table]" and len(parts) >= 3 and parts[0].isdigit():
            items.setdefault(parts[2], Item(parts[2], int(parts[0]), int(parts[1])))
    if not items:
        raise BusError(f"{path}: no [control table] section")
    return ControlTable(name, by_name[name], items, max(i.end for i in items.values()))


def model_spec(model: str) -> ModelSpec:
    """The emulator's figures for ``model``; raises BusError naming the emulated models."""
    name = canonical_model(model)
    if name not in MODELS:
        raise BusError(f"model {model!r} is not emulated; emulated models: {', '.join(MODELS)}")
    return MODELS[name]
