"""The emulated servo bus against the real dynamixel_sdk over a real pseudo-terminal.

Every test talks to ``EmulatedBus`` through the SDK's PortHandler/PacketHandler and group
classes exactly as the backend does; the bus's inspection API checks what the servos did.
Most buses use the manual clock (``realtime=False``), so motion and heating are stepped
exactly and no assertion depends on how fast the machine is. The SDK waits up to 200 ms
for a reply (``Port``): the emulator is a thread of this process, and on a loaded machine
its replies come tens of milliseconds late, past the SDK's own 34 ms.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Iterator

import pytest
from dynamixel_sdk import (COMM_RX_CORRUPT, COMM_RX_TIMEOUT, COMM_SUCCESS, GroupBulkRead, GroupBulkWrite,
                           GroupSyncRead, GroupSyncWrite, PacketHandler, PortHandler)
from dynamixel_sdk.protocol2_packet_handler import Protocol2PacketHandler
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from drivers.dynamixel import bus_cli, tables
from drivers.dynamixel.emulator import (EmulatedBus, Fault, FaultRates, PacketReader, ServoPhysics, ServoSpec,
                                        crc16, encode_packet, status_packet, stuff, unstuff)
from drivers.dynamixel.tables import ALERT_BIT, HardwareError, Instruction, StatusError
from runtime import cli
from runtime.base.errors import BusError

BAUD = 1_000_000
A = {name: item.address for name, item in tables.control_table("XL430-W250").items.items()}  # X430 share these
SERVOS = [ServoSpec(1, "XL430-W250"), ServoSpec(2, "XM430-W350"), ServoSpec(3, "XL430-W250")]
VELOCITY_TICKS_S_PER_UNIT = tables.VELOCITY_RPM_PER_UNIT * tables.TICKS_PER_REV / 60
REPLY_ALLOWANCE_MS = 200.0


class Port(PortHandler):
    """The SDK's port, waiting up to 200 ms for a reply (the SDK: 34 ms), so a busy host is not a silent servo."""

    def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 (SDK name)
        super().setPacketTimeout(packet_length)
        self.packet_timeout = self.tx_time_per_byte * packet_length + REPLY_ALLOWANCE_MS


class Link:
    """The SDK side: a PortHandler on the bus's pty, set up as docs/architecture.md asks (1 ms serial timeout)."""

    def __init__(self, bus: EmulatedBus, baud: int = BAUD) -> None:
        self.bus = bus
        self.port = Port(bus.port)
        assert self.port.openPort()
        self.baud(baud)
        self.ph = PacketHandler(2.0)

    def baud(self, baud: int) -> None:
        assert self.port.setBaudRate(baud)
        self.port.ser.timeout = 0.001  # setBaudRate reopens the port with the SDK's busy-polling timeout 0

    def read(self, servo_id: int, name: str) -> tuple[int, int, int]:
        """(value, comm result, error byte); signed items sign-extended."""
        item = self._item(servo_id, name)
        data, result, error = self.ph.readTxRx(self.port, servo_id, item.address, item.size)
        value = int.from_bytes(bytes(data), "little", signed=name in tables.SIGNED) if result == COMM_SUCCESS else 0
        return value, result, error

    def write(self, servo_id: int, name: str, value: int) -> tuple[int, int]:
        item = self._item(servo_id, name)
        data = list(value.to_bytes(item.size, "little", signed=value < 0))
        return self.ph.writeTxRx(self.port, servo_id, item.address, item.size, data)

    def _item(self, servo_id: int, name: str) -> tables.Item:
        return tables.control_table(self.bus.state(servo_id).model)[name]

    def barrier(self) -> None:
        """Wait until the bus has handled everything sent so far: broadcasts get no reply, a ping does."""
        assert self.ph.ping(self.port, self.bus.ids[0])[1] == COMM_SUCCESS

    def raw(self, packet: bytes) -> tuple[list[int], int]:
        """Send bytes as they are, then receive one status packet through the SDK."""
        self.port.clearPort()
        self.port.writePort(packet)
        self.port.setPacketTimeout(11)
        return self.ph.rxPacket(self.port, False)

    def close(self) -> None:
        self.port.closePort()


@pytest.fixture
def bus() -> Iterator[EmulatedBus]:
    with EmulatedBus(SERVOS, baud=BAUD, realtime=False) as b:
        yield b


@pytest.fixture
def link(bus: EmulatedBus) -> Iterator[Link]:
    lk = Link(bus)
    yield lk
    lk.close()


def wire_bytes(log: list, direction: str) -> bytes:
    return b"".join(r.data for r in log if r.direction == direction)


# -- codec: CRC, stuffing, packet framing --------------------------------------------------

def test_crc_of_the_e_manual_ping_packet() -> None:
    assert crc16(bytes.fromhex("FFFFFD0001030001")) == 0x4E19  # sent as 19 4E
    assert encode_packet(1, Instruction.PING) == bytes.fromhex("FFFFFD000103000119 4E".replace(" ", ""))


@given(st.binary(max_size=300))
def test_crc_matches_the_sdk(data: bytes) -> None:
    assert crc16(data) == Protocol2PacketHandler().updateCRC(0, list(data), len(data))


def _sdk_packet(packet_id: int, instruction: int, params: bytes) -> bytes:
    """The bytes the SDK's txPacket sends, from its own addStuffing and updateCRC."""
    ph = Protocol2PacketHandler()
    pkt = [0xFF, 0xFF, 0xFD, 0x00, packet_id, (len(params) + 3) & 0xFF, (len(params) + 3) >> 8, instruction,
           *params, 0, 0]
    pkt = ph.addStuffing(pkt)
    n = (pkt[5] | pkt[6] << 8) + 7
    crc = ph.updateCRC(0, pkt, n - 2)
    return bytes(pkt[:n - 2]) + bytes((crc & 0xFF, crc >> 8))


stuffable = st.lists(st.sampled_from([b"\xff", b"\xfd", b"\x00", b"\xff\xff\xfd", b"\x7f"]), max_size=40).map(b"".join)


@given(st.integers(0, 253), st.sampled_from(list(Instruction)), stuffable)
def test_packets_match_the_sdk_byte_for_byte(packet_id: int, instruction: int, params: bytes) -> None:
    ours = encode_packet(packet_id, instruction, params)
    assert ours == _sdk_packet(packet_id, instruction, params)
    assert ours.count(b"\xff\xff\xfd\xfd") >= params.count(b"\xff\xff\xfd")
    (decoded,) = PacketReader().feed(ours)
    assert (decoded.id, decoded.instruction, decoded.params, decoded.wire_bytes) == \
        (packet_id, instruction, params, len(ours))


@given(stuffable)
def test_unstuff_inverts_stuff_and_the_sdk_agrees(body: bytes) -> None:
    assert unstuff(stuff(body)) == body
    assume(body.count(b"\xff\xff\xfd") <= 1 and b"\xfd\xfd" not in body)  # test_what_the_sdk_does_not_stuff
    rx = Protocol2PacketHandler().removeStuffing(list(status_packet(7, 0, body)))
    assert bytes(rx[9:9 + len(body)]) == body  # 9: header, id, length, 0x55, error


@settings(max_examples=200)
@given(st.lists(st.tuples(st.binary(max_size=12).map(lambda b: b.replace(b"\xff", b"")),
                          st.integers(0, 252), stuffable), min_size=1, max_size=5),
       st.lists(st.integers(1, 20), max_size=6))
def test_reader_resynchronises_after_garbage(chunks: list[tuple[bytes, int, bytes]], cuts: list[int]) -> None:
    stream = b"".join(garbage + encode_packet(i, Instruction.WRITE, params) for garbage, i, params in chunks)
    reader, got, at = PacketReader(), [], 0
    for cut in cuts:  # the pty delivers bytes in arbitrary pieces
        got += reader.feed(stream[at:at + cut])
        at += cut
    got += reader.feed(stream[at:])
    assert [(p.id, p.params) for p in got] == [(i, params) for _, i, params in chunks]


# -- instructions through the SDK ----------------------------------------------------------

def test_ping_reports_model_number_and_firmware(link: Link) -> None:
    assert link.ph.ping(link.port, 1) == (1060, COMM_SUCCESS, 0)  # XL430-W250
    assert link.ph.ping(link.port, 2) == (1020, COMM_SUCCESS, 0)  # XM430-W350
    assert link.ph.ping(link.port, 9)[1] == COMM_RX_TIMEOUT
    assert link.read(1, "Firmware Version")[0] == tables.MODELS["XL430-W250"].firmware


def test_broadcast_ping_answers_every_servo_in_id_order(bus: EmulatedBus, link: Link) -> None:
    with bus.capture() as log:
        found, result = link.ph.broadcastPing(link.port)
    assert result == COMM_SUCCESS
    assert found == {1: [1060, 46], 2: [1020, 46], 3: [1060, 46]}
    assert [r.data[4] for r in log if r.direction == "reply"] == [1, 2, 3]


def test_factory_defaults_read_through_the_sdk(link: Link) -> None:
    expected = {"Baud Rate": 3, "Return Delay Time": 250, "Operating Mode": 3, "Min Position Limit": 0,
                "Max Position Limit": 4095, "Shutdown": 52, "Torque Enable": 0, "Status Return Level": 2,
                "Present Input Voltage": 120, "Present Temperature": 30, "Secondary(Shadow) ID": 255}
    for name, value in expected.items():
        assert link.read(1, name) == (value, COMM_SUCCESS, 0), name
    assert link.read(1, "Model Number")[0] == 1060
    assert link.read(1, "Velocity Limit")[0] == 265 and link.read(2, "Velocity Limit")[0] == 200
    assert link.read(1, "Temperature Limit")[0] == 72 and link.read(2, "Temperature Limit")[0] == 80
    assert link.read(1, "Present Position")[0] == 2048


def test_write_then_read_back(link: Link) -> None:
    assert link.write(1, "LED", 1) == (COMM_SUCCESS, 0)
    assert link.write(1, "Profile Velocity", 321) == (COMM_SUCCESS, 0)
    assert link.read(1, "LED")[0] == 1 and link.read(1, "Profile Velocity")[0] == 321


def test_eeprom_is_writable_only_with_torque_off(link: Link) -> None:
    assert link.write(1, "Return Delay Time", 0) == (COMM_SUCCESS, 0)
    assert link.write(1, "Torque Enable", 1) == (COMM_SUCCESS, 0)
    assert link.write(1, "Return Delay Time", 100) == (COMM_SUCCESS, StatusError.ACCESS)
    assert link.write(1, "Max Position Limit", 3000) == (COMM_SUCCESS, StatusError.ACCESS)
    assert link.read(1, "Return Delay Time")[0] == 0 and link.read(1, "Max Position Limit")[0] == 4095
    assert link.write(1, "Torque Enable", 0) == (COMM_SUCCESS, 0)
    assert link.write(1, "Return Delay Time", 100) == (COMM_SUCCESS, 0)


def test_read_only_items_refuse_writes(link: Link) -> None:
    for name in ("Present Position", "Model Number", "Hardware Error Status", "Present Temperature"):
        assert link.write(1, name, 5) == (COMM_SUCCESS, StatusError.ACCESS), name
    assert link.read(1, "Model Number")[0] == 1060
    error = link.ph.writeTxRx(link.port, 1, 14, 1, [0])[1]  # address 14 is no item at all
    assert error == StatusError.ACCESS


def test_values_out_of_range_are_refused(link: Link) -> None:
    assert link.write(1, "Operating Mode", 2) == (COMM_SUCCESS, StatusError.DATA_RANGE)
    assert link.write(1, "Baud Rate", 9) == (COMM_SUCCESS, StatusError.DATA_RANGE)
    assert link.write(1, "Goal Velocity", 1000) == (COMM_SUCCESS, StatusError.DATA_LIMIT)  # > Velocity Limit
    assert link.read(1, "Operating Mode")[0] == 3


def test_goal_position_is_clipped_to_the_position_limits(bus: EmulatedBus, link: Link) -> None:
    assert link.write(1, "Min Position Limit", 1000) == (COMM_SUCCESS, 0)
    assert link.write(1, "Max Position Limit", 3000) == (COMM_SUCCESS, 0)
    link.write(1, "Torque Enable", 1)
    assert link.write(1, "Goal Position", 4000) == (COMM_SUCCESS, 0)
    assert link.read(1, "Goal Position")[0] == 3000
    bus.advance(2.0)
    assert link.read(1, "Present Position")[0] == 3000
    link.write(1, "Goal Position", 10)
    assert link.read(1, "Goal Position")[0] == 1000


def test_moves_toward_the_goal_at_profile_velocity(bus: EmulatedBus, link: Link) -> None:
    link.write(1, "Profile Velocity", 100)  # 22.9 rev/min = 1563 ticks/s
    link.write(1, "Torque Enable", 1)
    link.write(1, "Goal Position", 3500)
    bus.advance(0.5)
    expected = 2048 + 0.5 * 100 * VELOCITY_TICKS_S_PER_UNIT
    assert link.read(1, "Present Position")[0] == round(expected)
    assert link.read(1, "Present Velocity")[0] == 100
    assert link.read(1, "Moving")[0] == 1
    assert bus.state(1).load_fraction > 0
    bus.advance(1.0)
    assert link.read(1, "Present Position")[0] == 3500
    assert link.read(1, "Moving")[0] == 0 and link.read(1, "Present Velocity")[0] == 0
    assert link.read(1, "Moving Status")[0] & 1  # in position


def test_profile_acceleration_ramps_speed_up_and_down(bus: EmulatedBus, link: Link) -> None:
    link.write(1, "Profile Velocity", 200)
    link.write(1, "Profile Acceleration", 50)  # 10729 rev/min^2: full speed after 0.26 s and 400 ticks
    link.write(1, "Torque Enable", 1)
    link.write(1, "Goal Position", 1000)
    speeds = []
    for _ in range(40):
        bus.advance(0.05)
        speeds.append(-link.read(1, "Present Velocity")[0])
    assert max(speeds) == 200 and speeds[0] < 100  # ramps up, never past the profile velocity
    assert speeds[-1] == 0 and link.read(1, "Present Position")[0] == 1000
    steps = [b - a for a, b in zip(speeds, speeds[1:])]
    assert max(abs(s) for s in steps) <= 50 * tables.ACCELERATION_RPM2_PER_UNIT / 60 * 0.05 / \
        tables.VELOCITY_RPM_PER_UNIT + 1


def test_motion_on_the_wall_clock_respects_the_velocity_limit() -> None:
    with EmulatedBus([ServoSpec(1)], baud=BAUD) as bus:
        link = Link(bus)
        link.write(1, "Profile Velocity", 50)
        link.write(1, "Torque Enable", 1)
        link.write(1, "Goal Position", 4000)
        start, t0 = bus.state(1).position_ticks, bus._t_s
        positions = [link.read(1, "Present Position")[0] for _ in range(20)]
        elapsed_s = bus._t_s - t0
        link.close()
    assert positions == sorted(positions) and positions[-1] > start
    assert positions[-1] - start <= 50 * VELOCITY_TICKS_S_PER_UNIT * elapsed_s + 1


def test_torque_off_holds_no_position(bus: EmulatedBus, link: Link) -> None:
    assert link.write(1, "Goal Position", 3000) == (COMM_SUCCESS, 0)
    bus.advance(2.0)
    assert link.read(1, "Present Position")[0] == 2048
    bus.write_item(1, "Present Position", 2500)  # pushed by hand: it stays there
    bus.advance(1.0)
    assert link.read(1, "Present Position")[0] == 2500
    link.write(1, "Torque Enable", 1)  # and torque on holds that pose instead of jumping
    assert link.read(1, "Goal Position")[0] == 2500


def test_byte_stuffing_on_the_wire_in_both_directions(bus: EmulatedBus, link: Link) -> None:
    goal = -131073  # little-endian FF FF FD FF: the packet carries a header-like FF FF FD
    assert goal.to_bytes(4, "little", signed=True) == b"\xff\xff\xfd\xff"
    assert link.write(1, "Operating Mode", tables.OperatingMode.EXTENDED_POSITION) == (COMM_SUCCESS, 0)
    link.write(1, "Torque Enable", 1)
    params = A["Goal Position"].to_bytes(2, "little") + goal.to_bytes(4, "little", signed=True)
    write = encode_packet(1, Instruction.WRITE, params)
    assert write == _sdk_packet(1, Instruction.WRITE, params)
    with bus.capture() as log:
        rx, result = link.raw(write)  # stuffed, as the protocol and the SDK's addStuffing have it
    assert result == COMM_SUCCESS and rx[8] == 0
    assert b"\xff\xff\xfd\xfd\xff" in wire_bytes(log, "request")
    assert bus.state(1).goal_ticks == goal  # the emulator unstuffed it
    bus.advance(40.0)
    with bus.capture() as log:
        assert link.read(1, "Present Position") == (goal, COMM_SUCCESS, 0)
    assert b"\xff\xff\xfd\xfd\xff" in wire_bytes(log, "reply")  # the emulator stuffed, the SDK unstuffed
    with bus.capture() as log:  # the SDK's own write of that goal goes out unstuffed (next test)
        assert link.write(1, "Goal Position", goal + 1) == (COMM_SUCCESS, 0)
        assert link.write(1, "Goal Position", goal) == (COMM_SUCCESS, 0)
    assert b"\xff\xff\xfd\xff" in wire_bytes(log, "request") and bus.state(1).goal_ticks == goal


def test_what_the_sdk_does_not_stuff() -> None:
    """dynamixel-sdk 4.1.0 facts the emulator copes with (a canary for an SDK upgrade).

    txPacket calls addStuffing but drops its result, so an instruction that needs stuffing
    goes out unstuffed; removeStuffing rewrites in place and misreads a second FD shortly
    after a stuffed one. Harmless for positions 0..4095, which never hold FF FF FD.
    """
    ph = Protocol2PacketHandler()
    packet = [0xFF, 0xFF, 0xFD, 0x00, 1, 9, 0, Instruction.WRITE, 0x74, 0, 0xFF, 0xFF, 0xFD, 0xFF, 0, 0]
    stuffed = ph.addStuffing(packet)
    assert len(stuffed) == len(packet) + 1 and packet[5] == 9  # the caller's list is left unstuffed
    body = b"\xff\xff\xfd\xff\xfd\xfd"
    rx = ph.removeStuffing(list(status_packet(7, 0, body)))
    assert (rx[5] | rx[6] << 8) - 4 == len(body) - 1  # one byte lost
    assert unstuff(stuff(body)) == body


def test_sync_read_and_fast_sync_read_of_several_servos(bus: EmulatedBus, link: Link) -> None:
    positions = {1: 100, 2: 2222, 3: 4000}
    for servo_id, ticks in positions.items():
        bus.write_item(servo_id, "Present Position", ticks)
    group = GroupSyncRead(link.port, link.ph, A["Present Velocity"], 8)  # velocity + position, as the backend
    for servo_id in positions:
        assert group.addParam(servo_id)
    assert group.txRxPacket() == COMM_SUCCESS
    assert {i: group.getData(i, A["Present Position"], 4) for i in positions} == positions
    with bus.capture() as log:
        assert group.fastSyncRead() == COMM_SUCCESS
    assert {i: group.getData(i, A["Present Position"], 4) for i in positions} == positions
    replies = [r.data for r in log if r.direction == "reply"]
    assert len(replies) == 1 and replies[0][4] == tables.BROADCAST_ID  # one combined status packet
    assert len(replies[0]) == 8 + (8 + 4) * 3


def test_sync_write_sets_each_servos_goal(bus: EmulatedBus, link: Link) -> None:
    group = GroupSyncWrite(link.port, link.ph, A["Goal Position"], 4)
    goals = {1: 1000, 2: 2000, 3: 3000}
    for servo_id, goal in goals.items():
        group.addParam(servo_id, list(goal.to_bytes(4, "little")))
    with bus.capture() as log:
        assert group.txPacket() == COMM_SUCCESS
        link.barrier()
    assert [r.data[4] for r in log if r.direction == "reply"] == [1]  # the barrier's ping only: a sync
    assert {i: bus.state(i).goal_ticks for i in goals} == goals


def test_bulk_read_and_bulk_write(bus: EmulatedBus, link: Link) -> None:
    write = GroupBulkWrite(link.port, link.ph)
    write.addParam(1, A["LED"], 1, [1])
    write.addParam(2, A["Profile Velocity"], 4, list((77).to_bytes(4, "little")))
    assert write.txPacket() == COMM_SUCCESS
    read = GroupBulkRead(link.port, link.ph)
    read.addParam(1, A["LED"], 1)
    read.addParam(2, A["Profile Velocity"], 4)
    assert read.txRxPacket() == COMM_SUCCESS
    assert read.getData(1, A["LED"], 1) == 1 and read.getData(2, A["Profile Velocity"], 4) == 77


def test_reg_write_takes_effect_on_action(bus: EmulatedBus, link: Link) -> None:
    assert link.ph.regWriteTxRx(link.port, 1, A["LED"], 1, [1]) == (COMM_SUCCESS, 0)
    assert link.read(1, "LED")[0] == 0 and link.read(1, "Registered Instruction")[0] == 1
    assert link.ph.action(link.port, tables.BROADCAST_ID) == COMM_SUCCESS
    assert link.read(1, "LED")[0] == 1 and link.read(1, "Registered Instruction")[0] == 0


def test_id_and_baud_changes_take_effect(bus: EmulatedBus, link: Link) -> None:
    assert link.write(1, "ID", 7) == (COMM_SUCCESS, 0)  # answered under the old ID
    assert link.ph.ping(link.port, 7)[1] == COMM_SUCCESS
    assert link.ph.ping(link.port, 1)[1] == COMM_RX_TIMEOUT
    assert link.write(7, "Baud Rate", 1) == (COMM_SUCCESS, 0)  # 57600: the reply still at the old baud
    assert link.ph.ping(link.port, 7)[1] == COMM_RX_TIMEOUT
    link.baud(57_600)
    assert link.ph.ping(link.port, 7) == (1060, COMM_SUCCESS, 0)
    assert link.ph.ping(link.port, 2)[1] == COMM_RX_TIMEOUT  # still at 1 Mbps


def test_factory_reset_keeps_what_it_is_asked_to(bus: EmulatedBus, link: Link) -> None:
    link.write(1, "Return Delay Time", 0)
    link.write(1, "ID", 5)
    assert link.ph.factoryReset(link.port, 5, tables.FactoryReset.KEEP_ID_AND_BAUD) == (COMM_SUCCESS, 0)
    bus.advance(0.2)  # it reboots
    assert link.read(5, "Return Delay Time")[0] == 250


def test_reboot_clears_a_hardware_error(bus: EmulatedBus, link: Link) -> None:
    link.write(1, "Torque Enable", 1)
    bus.raise_hardware_error(1, HardwareError.OVERLOAD)
    value, result, error = link.read(1, "Hardware Error Status")
    assert (value, result) == (HardwareError.OVERLOAD, COMM_SUCCESS) and error & ALERT_BIT
    assert link.read(1, "Torque Enable")[0] == 0  # Overload is in Shutdown: torque went off
    assert link.write(1, "Torque Enable", 1)[1] & ALERT_BIT
    assert link.read(1, "Torque Enable")[0] == 0  # and stays off until a reboot
    assert link.ph.reboot(link.port, 1) == (COMM_SUCCESS, ALERT_BIT)
    assert link.ph.ping(link.port, 1)[1] == COMM_RX_TIMEOUT  # still booting
    bus.advance(ServoPhysics().reboot_s)
    assert link.read(1, "Hardware Error Status") == (0, COMM_SUCCESS, 0)
    assert link.write(1, "Torque Enable", 1) == (COMM_SUCCESS, 0)


def test_overheating_under_load_raises_the_alert_and_turns_torque_off(bus: EmulatedBus, link: Link) -> None:
    link.write(1, "Torque Enable", 1)
    bus.set_external_load(1, 0.95)  # hard work, but short of an overload
    temperatures = []
    for _ in range(40):
        bus.advance(15.0)
        temperatures.append(link.read(1, "Present Temperature")[0])
    assert temperatures[0] > 30 and max(temperatures) >= 72  # up to the XL430's Temperature Limit
    value, result, error = link.read(1, "Hardware Error Status")
    assert value == HardwareError.OVERHEATING and error & ALERT_BIT
    assert link.ph.ping(link.port, 1)[2] & ALERT_BIT
    assert link.read(1, "Torque Enable")[0] == 0
    assert temperatures[-1] < max(temperatures)  # torque off: it cools
    assert link.read(2, "Hardware Error Status") == (0, COMM_SUCCESS, 0)


def test_sustained_overload_raises_overload(bus: EmulatedBus, link: Link) -> None:
    link.write(2, "Torque Enable", 1)
    bus.set_external_load(2, 1.2)
    bus.advance(1.0)
    assert link.read(2, "Present Current")[0] > 0 and link.read(2, "Torque Enable")[0] == 1
    bus.advance(1.5)
    assert link.read(2, "Hardware Error Status")[0] == HardwareError.OVERLOAD
    assert link.read(2, "Torque Enable")[0] == 0


def test_low_input_voltage_alerts_without_torque_off(bus: EmulatedBus, link: Link) -> None:
    link.write(1, "Torque Enable", 1)
    bus.set_input_voltage(1, 5.0)  # below Min Voltage Limit 6.0 V; Input Voltage is not in Shutdown
    value, _, error = link.read(1, "Hardware Error Status")
    assert value == HardwareError.INPUT_VOLTAGE and error & ALERT_BIT
    assert link.read(1, "Torque Enable")[0] == 1 and link.read(1, "Present Input Voltage")[0] == 50


def test_bus_watchdog_stops_a_servo_whose_host_went_silent(bus: EmulatedBus, link: Link) -> None:
    link.write(1, "Bus Watchdog", 5)  # 100 ms
    link.write(1, "Torque Enable", 1)
    link.write(1, "Goal Position", 4000)
    bus.advance(0.3)
    assert link.read(1, "Bus Watchdog")[0] == tables.BUS_WATCHDOG_TRIPPED
    stopped_at = link.read(1, "Present Position")[0]
    assert 2048 < stopped_at < 4000 and link.read(1, "Goal Position")[0] == stopped_at
    assert link.write(1, "Goal Position", 4000) == (COMM_SUCCESS, StatusError.DATA_RANGE)
    assert link.write(1, "Bus Watchdog", 0) == (COMM_SUCCESS, 0)
    assert link.write(1, "Goal Position", 4000) == (COMM_SUCCESS, 0)


def test_status_return_level_one_answers_reads_only(bus: EmulatedBus, link: Link) -> None:
    assert link.write(1, "Status Return Level", 1) == (COMM_SUCCESS, 0)
    assert link.write(1, "LED", 1)[0] == COMM_RX_TIMEOUT
    assert link.read(1, "LED") == (1, COMM_SUCCESS, 0)


def test_unknown_instruction_and_bad_crc_are_reported(link: Link) -> None:
    rx, result = link.raw(encode_packet(1, Instruction.CLEAR, b"\x01\x44\x58\x4c\x22"))
    assert result == COMM_SUCCESS and rx[8] == StatusError.INSTRUCTION
    bad = bytearray(encode_packet(1, Instruction.READ, bytes((A["LED"], 0, 1, 0))))
    bad[-1] ^= 0x55
    rx, result = link.raw(bytes(bad))
    assert result == COMM_SUCCESS and rx[4] == 1 and rx[8] == StatusError.CRC


def test_garbage_and_a_cut_packet_do_not_stop_the_servos(link: Link) -> None:
    # Garbage, then a header promising 10 more bytes that never come, then a ping, in one write,
    # so the emulator sees them together (separate writes would race its 10 ms stale-packet timer).
    cut = bytes.fromhex("FFFFFD00010A0002")
    rx, result = link.raw(b"\x00\x13\xff\xfd\x42" + cut + encode_packet(1, Instruction.PING, b""))
    assert result == COMM_SUCCESS and rx[4] == 1 and rx[8] == 0  # found by resynchronising on its header
    assert rx[9] | rx[10] << 8 == 1060
    assert link.ph.ping(link.port, 2) == (1020, COMM_SUCCESS, 0)


# -- faults ---------------------------------------------------------------------------------

@pytest.mark.parametrize(("fault", "result"), [(Fault.DROP, COMM_RX_TIMEOUT), (Fault.CORRUPT, COMM_RX_CORRUPT),
                                               (Fault.TRUNCATE, COMM_RX_CORRUPT)])
def test_reply_faults_seen_by_the_sdk(bus: EmulatedBus, link: Link, fault: Fault, result: int) -> None:
    bus.inject(1, fault)
    assert link.read(1, "Present Position")[1] == result
    assert link.read(1, "Present Position") == (2048, COMM_SUCCESS, 0)  # the next reply is fine


@pytest.mark.parametrize(("servo_id", "fault", "result"), [
    (1, Fault.DROP, COMM_RX_TIMEOUT),  # the first servo silent: nobody sends the header
    (2, Fault.DROP, COMM_RX_CORRUPT),  # a later one: the packet stops short of its length
    (3, Fault.CORRUPT, COMM_RX_CORRUPT), (2, Fault.TRUNCATE, COMM_RX_CORRUPT)])
def test_one_faulty_part_fails_the_whole_fast_sync_read(bus: EmulatedBus, link: Link, servo_id: int, fault: Fault,
                                                         result: int) -> None:
    group = GroupSyncRead(link.port, link.ph, A["Present Position"], 4)
    for i in (1, 2, 3):
        group.addParam(i)
    bus.inject(servo_id, fault)
    assert group.fastSyncRead() == result
    assert group.fastSyncRead() == COMM_SUCCESS


def test_a_vanished_servo_fails_group_reads_and_comes_back(bus: EmulatedBus, link: Link) -> None:
    group = GroupSyncRead(link.port, link.ph, A["Present Position"], 4)
    for i in (1, 2, 3):
        group.addParam(i)
    bus.vanish(2)
    assert not bus.state(2).present
    assert link.ph.ping(link.port, 2)[1] == COMM_RX_TIMEOUT
    assert group.txRxPacket() == COMM_RX_TIMEOUT
    assert group.fastSyncRead() != COMM_SUCCESS
    assert link.ph.ping(link.port, 3)[1] == COMM_SUCCESS  # the others still answer
    bus.reappear(2)
    assert group.txRxPacket() == COMM_SUCCESS and group.fastSyncRead() == COMM_SUCCESS
    bus.vanish(3, duration_s=1.0)
    assert link.ph.ping(link.port, 3)[1] == COMM_RX_TIMEOUT
    bus.advance(1.0)
    assert link.ph.ping(link.port, 3)[1] == COMM_SUCCESS


def test_servos_vanish_at_the_configured_rate_and_come_back() -> None:
    rates = FaultRates(vanish_per_s=0.5, vanish_s=0.5)
    with EmulatedBus([ServoSpec(1)], baud=BAUD, realtime=False, faults=rates, seed=1) as bus:
        link = Link(bus)
        away = 0
        for _ in range(1000):  # 100 s
            bus.advance(0.1)
            away += not bus.state(1).present
        assert 30 <= bus.counters["vanished"] <= 70  # Poisson, mean 50 less the time spent away
        assert away == pytest.approx(5 * bus.counters["vanished"], abs=bus.counters["vanished"])
        while not bus.state(1).present:
            bus.advance(0.1)
        assert link.ph.ping(link.port, 1)[1] == COMM_SUCCESS
        link.close()


def _results(seed: int) -> list[int]:
    with EmulatedBus([ServoSpec(1)], baud=BAUD, realtime=False, faults=FaultRates(corrupt=0.4), seed=seed) as bus:
        link = Link(bus)
        out = [link.ph.ping(link.port, 1)[1] for _ in range(30)]
        link.close()
    return out


def test_fault_rates_repeat_with_the_seed() -> None:
    first = _results(seed=3)
    assert first == _results(seed=3)
    assert 0 < first.count(COMM_RX_CORRUPT) < 30 and set(first) == {COMM_SUCCESS, COMM_RX_CORRUPT}
    assert first != _results(seed=4)


def test_a_late_reply_is_read_by_the_next_transaction(bus: EmulatedBus, link: Link) -> None:
    """A canary for dynamixel-sdk 4.1.0: a fast sync read takes any status packet for its reply."""
    group = GroupSyncRead(link.port, link.ph, A["Present Position"], 4)
    for i in (1, 2, 3):
        group.addParam(i)
    bus.inject(1, Fault.LATE)
    with bus.capture() as log:
        assert link.ph.ping(link.port, 1)[1] == COMM_RX_TIMEOUT  # held back
        assert link.ph.ping(link.port, 2) == (1020, COMM_SUCCESS, 0)  # a ping skips a reply from another ID
    assert [r.data[4] for r in log if r.direction == "reply"] == [1, 2]  # the late one went out first
    bus.inject(3, Fault.LATE)
    assert link.ph.ping(link.port, 3)[1] == COMM_RX_TIMEOUT
    with pytest.raises(IndexError):  # the stale ping reply of ID 3 taken for the fast read's: the SDK fails
        group.fastSyncRead()
    assert group.fastSyncRead() == COMM_SUCCESS


def test_old_firmware_ignores_fast_sync_read() -> None:
    with EmulatedBus([ServoSpec(1, firmware=44), ServoSpec(2)], baud=BAUD, realtime=False) as bus:
        old = Link(bus)
        group = GroupSyncRead(old.port, old.ph, A["Present Position"], 4)
        group.addParam(1)
        group.addParam(2)
        assert group.fastSyncRead() == COMM_RX_TIMEOUT
        assert group.txRxPacket() == COMM_SUCCESS
        old.close()


def test_wire_time_mode_still_speaks_the_protocol() -> None:
    with EmulatedBus(SERVOS, baud=BAUD, wire_time=True, return_delay_us=0) as bus:
        link = Link(bus)
        group = GroupSyncRead(link.port, link.ph, A["Present Position"], 4)
        for i in (1, 2, 3):
            group.addParam(i)
        assert group.fastSyncRead() == COMM_SUCCESS and group.txRxPacket() == COMM_SUCCESS
        assert link.ph.ping(link.port, 2) == (1020, COMM_SUCCESS, 0)
        link.close()


def test_bad_bus_configurations_are_refused() -> None:
    with pytest.raises(BusError, match="not a Dynamixel baud rate"):
        EmulatedBus([ServoSpec(1)], baud=12345)
    with pytest.raises(BusError, match="distinct"):
        EmulatedBus([ServoSpec(1), ServoSpec(1)])
    with pytest.raises(BusError, match="emulated models: XL430-W250, XM430-W350"):
        EmulatedBus([ServoSpec(1, "AX-12A")])


# -- amble bus -------------------------------------------------------------------------------

def test_scan_lists_ids_models_firmware_and_fast_sync_read(capsys: pytest.CaptureFixture[str]) -> None:
    with EmulatedBus([ServoSpec(1), ServoSpec(4, "XM430-W350", firmware=44)], baud=57_600) as bus:
        assert cli.main(["bus", "scan", "--port", bus.port]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"{bus.port} at 57600 baud: 2 servos"
    assert lines[2].split() == ["1", "1060", "XL430-W250", "46", "yes", "none"]
    assert lines[3].split() == ["4", "1020", "XM430-W350", "44", "no", "none"]


def test_scan_asks_again_after_a_bad_reply(capsys: pytest.CaptureFixture[str]) -> None:
    """Seed 1 draws: both ping replies fine, then a CRC error on servo 1's Fast Sync Read, then fine again."""
    with EmulatedBus([ServoSpec(1), ServoSpec(4, "XM430-W350", firmware=44)], baud=57_600,
                     faults=FaultRates(corrupt=0.3), seed=1) as bus:
        assert cli.main(["bus", "scan", "--port", bus.port]) == 0
        assert bus.counters["fault_corrupt"] == 1
    lines = capsys.readouterr().out.splitlines()
    assert lines[2].split() == ["1", "1060", "XL430-W250", "46", "yes", "none"]  # not "no" for one bad reply
    assert lines[3].split() == ["4", "1020", "XM430-W350", "44", "no", "none"]


def test_scan_of_a_bad_port_is_one_message_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["bus", "scan", "--port", "/dev/no-such-port"]) == 2
    err = capsys.readouterr().err
    assert err == "amble: error: cannot open serial port '/dev/no-such-port': No such file or directory\n"


def test_emulate_serves_the_rig_until_sigterm() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "runtime.cli", "bus", "emulate", "--rig", "upper_body_xl430"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port_name = proc.stdout.readline().strip()  # type: ignore[union-attr]
        assert port_name.startswith("/dev/")
        baud, found = bus_cli.scan(port_name, (1_000_000,))
        assert [f.id for f in found] == list(range(1, 15)) and all(f.fast_sync_read for f in found)
        assert {f.model for f in found} == {"XL430-W250", "XM430-W350"}
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0 and "stopped" in err
    assert not os.path.exists(port_name)


def test_emulate_needs_a_rig_or_ids(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["bus", "emulate"]) == 2
    assert cli.main(["bus", "emulate", "--ids", "1-x"]) == 2
    assert "expected IDs like 1-14" in capsys.readouterr().err
    assert bus_cli.parse_ids("1-3,7") == [1, 2, 3, 7]
