"""The ``dynamixel`` backend: a servo rig on a Protocol 2.0 bus, every byte through the real dynamixel_sdk.

It sits at the bottom of the tick. ``write`` maps the runtime's canonical targets onto
the rig's joints (``drivers.dynamixel.rig``), clamps and rate-limits them and sync-writes Goal
Position; ``read`` fast-sync-reads Present Position (sync read on firmware without fast
sync read), retries failed reads within the tick, quarantines a servo that
keeps failing and re-probes it, and polls Hardware Error Status at a low rate because
the SDK's group reads drop the error byte, Bus Watchdog in the same read (one that fired
unnoticed would leave the servos refusing every goal). ``open`` configures every servo with
torque off (EEPROM writes need it), sets the goal to where the servo is, then enables torque;
``close`` eases to the rest pose within a bounded time, turns torque off and says what it did
("eased to rest, torque off on 14 of 14"); a start-up that fails says what state it left the
servos in (torque never turned on: as they were).

Messages go to the ``amble.dynamixel`` logger (``logging``): start-up and the close summary
at INFO, lost, faulted and re-armed servos at WARNING, a servo whose torque could not be
turned off at ERROR. The ``amble`` command configures the handler (``--quiet``, ``--verbose``).

Measured state (``read``) and ``joints`` are the rig's joints, not the canonical ones:
a rig joint such as torso yaw is a sum of canonical joints and has no single inverse.
Measured velocity is the change of position between reads: reading Present Velocity in
the same fast sync read would break it, because the SDK does not undo byte stuffing in
fast sync read replies, and a small negative velocity followed by a position whose low
byte is 0xFD contains FF FF FD and is stuffed. Positions alone (0..4095) never are.
"""

from __future__ import annotations

import contextlib
import logging
import math
import signal
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal, Protocol

import numpy as np

from drivers.backend import FaultEvent, JointState
from runtime.base.errors import AmbleError, BusError
from runtime.behaviour.resources import Resource, labels
from runtime.body.joints import JointSpec, limits, safe_targets

from . import tables
from .rig import Rig, RigJoint, RigMap, load_rig, rad_to_ticks, ticks_to_rad

if TYPE_CHECKING:
    from .emulator import EmulatedBus

_GOAL, _POSITION = "Goal Position", "Present Position"
_RAD_S_PER_VELOCITY_UNIT = tables.VELOCITY_RPM_PER_UNIT * 2 * math.pi / 60
_RAD_S2_PER_ACCELERATION_UNIT = tables.ACCELERATION_RPM2_PER_UNIT * 2 * math.pi / 3600
_SHUTDOWN_ERRORS = (tables.HardwareError.OVERHEATING | tables.HardwareError.OVERLOAD
                    | tables.HardwareError.ELECTRICAL_SHOCK | tables.HardwareError.MOTOR_ENCODER)
_SYSFS_USB_SERIAL = Path("/sys/bus/usb-serial/devices")
_COMM_RX_CORRUPT = -3002  # dynamixel_sdk's COMM_RX_CORRUPT (the SDK is imported only when a port opens)
_log = logging.getLogger("amble.dynamixel")
try:
    import termios

    # pyserial's SerialException is an OSError; a vanished tty raises termios.error
    _PORT_FAILURES: tuple[type[BaseException], ...] = (OSError, termios.error)
except ImportError:  # not a POSIX system
    _PORT_FAILURES = (OSError,)


class _Sdk(Protocol):
    """The part of the SDK's Protocol2PacketHandler this backend uses (the SDK is untyped)."""

    def ping(self, port: object, dxl_id: int) -> tuple[int, int, int]: ...
    def getTxRxResult(self, result: int) -> str: ...  # noqa: N802 (SDK name)
    def readTxRx(self, port: object, dxl_id: int, address: int, length: int) -> tuple[list[int], int, int]: ...
    def write1ByteTxRx(self, port: object, dxl_id: int, address: int, data: int) -> tuple[int, int]: ...
    def write2ByteTxRx(self, port: object, dxl_id: int, address: int, data: int) -> tuple[int, int]: ...
    def write4ByteTxRx(self, port: object, dxl_id: int, address: int, data: int) -> tuple[int, int]: ...


@dataclass
class BusStats:
    """Counters for the status line and the end-of-run summary."""

    comm_errors: int = 0         # failed packets (timeout, corrupt reply), retries included
    retries: int = 0             # group reads tried again within the same tick
    read_mode: str = "fast sync read"



def latency_timer_warning(port: str, sysfs: Path = _SYSFS_USB_SERIAL) -> tuple[float | None, str | None]:
    """(the USB adapter's latency timer in ms or None, a warning when it is above 1 ms) on Linux.

    FTDI adapters hold received bytes up to 16 ms by default, so every reply waits that long.
    """
    if not sys.platform.startswith("linux"):
        return None, None
    tty = Path(port).resolve().name
    path = sysfs / tty / "latency_timer"
    try:
        latency_ms = float(path.read_text().strip())
    except (OSError, ValueError):
        return None, None
    if latency_ms <= 1:
        return latency_ms, None
    return latency_ms, (f"{tty}: USB latency timer is {latency_ms:g} ms (above 1 ms), so every servo reply "
                        f"waits that long. Fix now: echo 1 | sudo tee {path}  - or for good, a udev rule: "
                        f'ACTION=="add", SUBSYSTEM=="usb-serial", DRIVER=="ftdi_sio", ATTR{{latency_timer}}="1"')


class DynamixelBackend:
    """A rig of Dynamixel X-series servos.

    rig: shipped rig name or path; port: serial device, or ``emulated`` for an in-process
    emulated bus of the rig's servos; baud_bps: overrides the rig's. joint_space:
    ``canonical`` (the runtime's skeleton, mapped through the rig) or ``rig`` (targets for
    the rig's own joints, as the conformance check drives it). Constructing does no I/O.
    After ``close``, ``outcome`` says what close did (also logged).
    """

    wall_clock = True  # hardware: its time moves by itself, so the runtime must follow the wall clock

    def __init__(self, rig: str | Path | Rig = "upper_body_xl430", port: str | None = None,
                 baud_bps: int | None = None, joint_space: Literal["canonical", "rig"] = "canonical") -> None:
        self.rig = rig if isinstance(rig, Rig) else load_rig(rig)
        self.port_name = port or self.rig.bus.port
        self.baud_bps = baud_bps or self.rig.bus.baud_bps
        if joint_space not in ("canonical", "rig"):
            raise AmbleError(f"joint_space must be 'canonical' or 'rig', got {joint_space!r}")
        self.joint_space = joint_space
        self.joints: tuple[JointSpec, ...] = self.rig.specs
        self.stats = BusStats()
        self.emulator: EmulatedBus | None = None  # started by open when port is "emulated"
        n = len(self.rig.joints)
        table = tables.control_table(self.rig.joints[0].model.name)
        for j in self.rig.joints:  # group packets address every servo at once
            other = tables.control_table(j.model.name)
            if other[_GOAL] != table[_GOAL] or other[_POSITION] != table[_POSITION]:
                raise BusError(f"{j.name}: a {j.model.name} keeps {_GOAL}/{_POSITION} at other addresses than a "
                               f"{self.rig.joints[0].model.name}; one sync packet cannot drive both")
        self._table = table
        self._ids = np.array([j.servo_id for j in self.rig.joints])
        self._zero = np.array([j.zero_ticks for j in self.rig.joints])
        self._direction = np.array([j.direction for j in self.rig.joints])
        self._ticks_per_rad = np.array([j.model.ticks_per_rad for j in self.rig.joints])
        self._rest_rad = np.array([j.rest_rad for j in self.rig.joints])
        self._goal_rad = self._rest_rad.copy()          # (n,) last goal sent
        self._position_rad = self._rest_rad.copy()      # (n,) last measured
        self._velocity_rad_s = np.zeros(n)               # (n,) from successive positions
        self._measured_s = np.zeros(n)                   # (n,) monotonic time of each last position
        self._active = np.zeros(n, dtype=bool)          # on the bus, torque on, in the group packets
        self._silent_ticks = np.zeros(n, dtype=int)     # consecutive ticks without a reply
        self._written = np.zeros(n, dtype=bool)         # sent a write: close owes it a torque off
        self._torque_sent = np.zeros(n, dtype=bool)     # sent Torque Enable = 1 (it may be on)
        self._rest = "not eased to rest"                # what easing to rest did, for the outcome
        self.outcome = ""                               # what close did, once it has run
        self._lost: dict[int, str] = {}                 # joint index -> why (quarantined or faulted)
        self._quarantined: dict[int, float] = {}        # joint index -> next re-probe time (monotonic s)
        self._warned: set[tuple[int, int]] = set()      # (joint, hardware error bit) already reported
        self._events: list[FaultEvent] = []
        self._map: RigMap | None = None
        self._n_driven = n
        self._dt_s = 0.0
        self._last_write_s = 0.0
        self._health_next_s = 0.0
        self._health_index = 0
        self._fast = True
        self._patience_s = 0.0  # start-up: how long a packet without a reply is sent again (faults.startup_patience_s)
        self._port: object | None = None
        self._sdk: _Sdk | None = None
        self._torque = False
        self._closed = False

    # -- lifecycle ---------------------------------------------------------------------------
    def open(self, joints: tuple[JointSpec, ...], n_agents: int, dt_s: float) -> None:
        """Connect, check and configure every servo, then enable torque holding the present pose.

        Raises BusError (port, missing or mismatched servos; once the port is open, the message
        ends with the state the servos are left in) and AmbleError (more than one agent).
        """
        if n_agents != 1:
            raise AmbleError(f"a servo rig is one body: run it with one agent (--agents 1), got {n_agents}")
        if not dt_s > 0:
            raise AmbleError(f"the control period must be positive, got {dt_s!r} s")
        names = tuple(j.name for j in joints)
        if self.joint_space == "rig":
            if names != self.rig.names:
                raise AmbleError(f"joint_space 'rig' drives the rig's joints {', '.join(self.rig.names)}; "
                                 f"got {', '.join(names) or 'none'}")
        else:
            self._map = RigMap(self.rig, names)
            _log.info("rig %s: %s", self.rig.name, self._map.describe())
        self._n_driven, self._dt_s = len(joints), dt_s
        try:
            with self._port_failures():
                self._connect()
                self._start()
        except AmbleError as exc:  # a refused start: one message that also says what state the servos are in
            port_opened = self._sdk is not None
            self._shut_down(report=False)
            if port_opened:
                exc.args = (f"{exc}; {self.outcome}",)
            raise
        except BaseException:  # Ctrl-C during start-up: leave the servos safe, and say so
            self._shut_down()
            raise

    def _connect(self) -> None:
        from dynamixel_sdk import PacketHandler, PortHandler

        class Port(PortHandler):  # type: ignore[misc]
            """The SDK's port, with packet timeouts sized for the adapter's real latency.

            The SDK allows 2 x 16 ms of USB latency per packet, so one silent servo costs
            34 ms - three ticks at 100 Hz; with the latency timer at 1 ms that is waste.
            """

            latency_ms = 16.0

            def setPacketTimeout(self, packet_length: int) -> None:  # noqa: N802 (SDK name)
                self.packet_start_time = self.getCurrentTime()
                self.packet_timeout = self.tx_time_per_byte * packet_length + 2 * self.latency_ms + 2.0

        if self.port_name == "emulated":
            from .emulator import EmulatedBus, ServoSpec

            self.emulator = EmulatedBus([ServoSpec(j.servo_id, j.model.name) for j in self.rig.joints],
                                        baud=self.baud_bps).start()
            self.port_name = self.emulator.port
            _log.info("emulated bus of %d servos on %s", len(self.rig.joints), self.port_name)
        import serial

        port = Port(self.port_name)
        try:
            opened = port.openPort() and (port.getBaudRate() == self.baud_bps or port.setBaudRate(self.baud_bps))
        except (serial.SerialException, OSError) as exc:
            raise BusError(f"cannot open serial port {self.port_name}: {exc}; is the adapter plugged in? "
                           "(pass --port, or --port emulated to try without hardware)") from None
        if not opened:
            raise BusError(f"cannot open {self.port_name} at {self.baud_bps} bps (a baud rate the SDK supports?)")
        port.ser.timeout = tables.SERIAL_TIMEOUT_S
        latency_ms, warning = latency_timer_warning(self.port_name)
        port.latency_ms = max(self.rig.bus.latency_ms, latency_ms or 0.0)
        if warning:
            _log.warning("%s", warning)
        self._port, self._sdk = port, PacketHandler(2.0)

    def _start(self) -> None:
        """Ping, check models, configure with torque off, hold the present pose, enable torque."""
        try:
            self._start_patiently()
        finally:
            self._patience_s = 0.0

    def _start_patiently(self) -> None:
        found = {i: self._ping(i) for i in range(len(self.rig.joints))}
        if any(number is not None for number in found.values()):  # the bus answers: a busy host is no reason to
            self._patience_s = self.rig.faults.startup_patience_s  # give up on a servo; a wrong baud fails at once
            found |= {i: self._ping(i) for i, number in found.items() if number is None}
        missing = [self.rig.joints[i] for i, number in found.items() if number is None]
        if len(missing) == len(self.rig.joints):
            factory = self.rig.bus.factory_baud_bps
            other = f"; the factory default is {factory} bps (--baud {factory})" if self.baud_bps != factory else ""
            raise BusError(f"no servo answered on {self.port_name} at {self.baud_bps} bps: check power and "
                           f"cabling, and the servos' baud rate (`amble bus scan --port {self.port_name}` tries "
                           f"every rate{other})")
        if missing:
            raise BusError(f"no reply from {_named(missing)} on {self.port_name} at {self.baud_bps} bps "
                           f"(the other {len(self.rig.joints) - len(missing)} answered): check its cable and ID")
        wrong = [(j, found[i]) for i, j in enumerate(self.rig.joints) if found[i] != j.model.number]
        if wrong:
            raise BusError("servo model differs from the rig: " + "; ".join(
                f"{j.name} (ID {j.servo_id}) is a {tables.model_name(number) or 'unknown model'} "
                f"(model number {number}), {self.rig.file} says {j.model.name}" for j, number in wrong))
        from dynamixel_sdk import GroupSyncRead, GroupSyncWrite

        goal, position = self._table[_GOAL], self._table[_POSITION]
        self._goal_write = GroupSyncWrite(self._port, self._sdk, goal.address, goal.size)
        self._state_read = GroupSyncRead(self._port, self._sdk, position.address, position.size)
        for i in range(len(self.rig.joints)):
            self._configure(i)
        self._torque = True
        for i in range(len(self.rig.joints)):
            if i not in self._lost:
                self._join(i)
        self._choose_read_mode()
        self._last_write_s = self._health_next_s = time.monotonic()
        _log.info("%d of %d servos on %s at %d bps, torque on (%s)", int(self._active.sum()), len(self.rig.joints),
                  self.port_name, self.baud_bps, self.stats.read_mode)

    def _configure(self, i: int) -> None:
        """Torque off, then EEPROM (written only when it differs, to spare it), then RAM settings."""
        j = self.rig.joints[i]
        self._must(i, "Torque Enable", 0)
        error_bits = self._must_read(i, "Hardware Error Status")
        if error_bits & _SHUTDOWN_ERRORS:
            self._fault(i, error_bits, at_start=True)
            return
        lo, hi = sorted((j.to_ticks(j.min_rad), j.to_ticks(j.max_rad)))
        eeprom = {"Return Delay Time": self.rig.bus.return_delay_us // 2,
                  "Drive Mode": 0,  # velocity-based profile, normal direction: direction is the rig's business
                  "Operating Mode": int(tables.OperatingMode.POSITION),
                  "Min Position Limit": lo, "Max Position Limit": hi}
        for name, value in eeprom.items():
            if (was := self._must_read(i, name)) != value:
                _log.debug("%s (ID %d): EEPROM %s %d -> %d", j.name, j.servo_id, name, was, value)
                self._must(i, name, value)
        self._must(i, "Profile Velocity", max(1, int(j.max_velocity_rad_s / _RAD_S_PER_VELOCITY_UNIT)))
        self._must(i, "Profile Acceleration", max(1, int(j.max_acceleration_rad_s2 / _RAD_S2_PER_ACCELERATION_UNIT)))
        self._must(i, "Bus Watchdog", 0)  # clears a watchdog that fired (it reads -1 until 0 is written)

    def _join(self, i: int) -> None:
        """Hold where the servo is (inside its limits), arm the watchdog, enable torque, add to the group packets."""
        j = self.rig.joints[i]
        present = _signed(self._must_read(i, "Present Position"))
        here_rad = float(ticks_to_rad(present, j.zero_ticks, j.direction, j.model.ticks_per_rad))
        hold_rad = min(max(here_rad, j.min_rad), j.max_rad)
        if hold_rad != here_rad:
            _log.warning("%s is at %.3f rad, outside its limits %g..%g: it moves to the nearest limit at its "
                         "profile velocity", j.name, here_rad, j.min_rad, j.max_rad)
        self._must(i, _GOAL, j.to_ticks(hold_rad))  # torque on must not jump to a stale goal
        self._must(i, "Bus Watchdog", self.rig.bus.bus_watchdog_ms // 20)
        self._torque_sent[i] = True  # from here on it may be on, even if the write below gets no reply
        self._must(i, "Torque Enable", 1)
        self._goal_rad[i], self._position_rad[i], self._velocity_rad_s[i] = hold_rad, here_rad, 0.0
        self._measured_s[i] = time.monotonic()
        self._goal_write.addParam(j.servo_id, _le(j.to_ticks(hold_rad), 4))
        self._state_read.addParam(j.servo_id)
        self._active[i], self._silent_ticks[i] = True, 0

    def _choose_read_mode(self) -> None:
        """Fast sync read when the servos answer it, else sync read (older firmware)."""
        if not self._active.any():
            return
        for fast in (True, False):
            self._fast = fast
            if any(self._group_read() == 0 for _ in self._tries(1)):  # patiently: a stall is no old firmware
                self.stats.read_mode = "fast sync read" if fast else "sync read"
                if not fast:
                    _log.warning("fast sync read got no valid reply (firmware older than v45?); using sync read")
                return
        raise BusError(f"group read of {_POSITION} fails on {self.port_name} although every servo answers a "
                       "ping; a servo with an old firmware or a duplicate ID on the bus?")

    def close(self) -> None:
        """Ease to the rest pose (at most ``close.timeout_s``), then torque off on every servo; logs
        ``outcome``. Safe to repeat."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._torque and self._active.any():
                with self._port_failures():
                    self._ease_to_rest()
            elif self._torque:
                self._rest = "not eased to rest (no servo answering)"
        except BusError as exc:
            self._rest = f"not eased to rest ({exc})"
        finally:
            self._shut_down()

    def _ease_to_rest(self) -> None:
        """Goals toward rest at the velocity limits until every servo is within ``close.tolerance_rad`` of it,
        or ``close.timeout_s`` has passed. A pause as long as the bus watchdog on the way (a busy host) re-arms
        the servos, and so does the start, whether or not it fired (an interrupted loop may have gone silent,
        a trip may have gone unnoticed): a stopped servo refuses every goal, the way to rest too."""
        port = self._port
        port.is_using = False  # an interrupt inside an SDK call leaves the port marked busy for good
        deadline = time.monotonic() + self.rig.close.timeout_s
        step_s = min(self._dt_s, 0.02)
        watchdog_s = self.rig.bus.bus_watchdog_ms / 1000
        active = self._active.copy()
        sent_s = -math.inf  # when the last packet went out
        while (now := time.monotonic()) < deadline:
            if watchdog_s and now - sent_s >= watchdog_s:
                self._rearm()
            sent_s = time.monotonic()
            goal = safe_targets(self._rest_rad[None], self._goal_rad[None], self.joints, step_s)[0]
            self._send(np.where(active, goal, self._goal_rad))  # sent again once at rest: a re-armed servo needs it
            time.sleep(step_s)
            if np.allclose(self._goal_rad[active], self._rest_rad[active]):
                sent_s = time.monotonic()
                self._group_read()
                if np.all(np.abs(self._position_rad - self._rest_rad)[active] <= self.rig.close.tolerance_rad):
                    self._rest = "eased to rest"
                    return
        far = [self.rig.joints[i].name for i in np.flatnonzero(active)
               if abs(self._position_rad[i] - self._rest_rad[i]) > self.rig.close.tolerance_rad]
        self._rest = f"rest not reached within {self.rig.close.timeout_s:g} s by {', '.join(far)}"

    def _shut_down(self, report: bool = True) -> None:
        """Torque off on every servo written to (with signals held off), close the port, stop an emulator.

        Sets ``outcome``; with ``report`` logs it (ERROR when a servo that may be under torque did not
        acknowledge its torque off). A servo never written to is left as it was.
        """
        try:
            if self._port is not None and self._sdk is not None:
                with _signals_deferred():
                    self._port.is_using = False
                    tried = [i for i in range(len(self.rig.joints)) if self._written[i]]
                    failed = tried
                    try:
                        failed = [i for i in tried if self._try(i, "Torque Enable", 0) is not None]
                        self._port.closePort()
                    except _PORT_FAILURES as exc:
                        _log.error("serial port %s failed while turning torque off (%s)", self.port_name, exc)
                    self._torque = False
                    self._active[:] = False
                    level, self.outcome = self._outcome(failed)
                    if report:  # inside: a Ctrl-C held off above arrives as the block ends and must not lose this
                        _log.log(level, self.outcome)
        finally:
            self._port = None
            if self.emulator is not None:
                self.emulator.stop()

    def _outcome(self, failed: list[int]) -> tuple[int, str]:
        """(log level, what the shut-down left): e.g. "eased to rest, torque off on 14 of 14".

        failed: the servos that did not acknowledge their torque off.
        """
        if not self._torque_sent.any():  # start-up stopped before torque on: say that, not "cut power"
            if not self._written.any():
                return logging.INFO, "torque was never turned on, the servos are as they were"
            if not failed:
                return logging.INFO, "torque was never turned on"
            return logging.WARNING, f"torque was never turned on; no reply from {_named(self._joints(failed))}"
        text = f"{self._rest}, torque off on {int(self._written.sum()) - len(failed)} of {len(self.rig.joints)}"
        maybe_on = self._joints([i for i in failed if self._torque_sent[i]])
        never_on = self._joints([i for i in failed if not self._torque_sent[i]])
        if never_on:
            text += f"; no reply from {_named(never_on)}, whose torque was never turned on"
        if maybe_on:
            return logging.ERROR, f"{text}; could not turn torque off on {_named(maybe_on)}: no reply; cut servo power"
        return (logging.INFO if self._rest == "eased to rest" and not never_on else logging.WARNING), text

    def _joints(self, indices: list[int]) -> list[RigJoint]:
        return [self.rig.joints[i] for i in indices]

    # -- each tick -----------------------------------------------------------------------------
    def write(self, targets_rad: np.ndarray) -> None:
        """targets_rad: (1, n_joints given to open), rad. Mapped, clamped, rate-limited, sync-written.

        Raises ValueError for a wrong shape or a non-finite target (nothing is sent).
        """
        targets = np.asarray(targets_rad, dtype=np.float64)
        if targets.shape != (1, self._n_driven):
            raise ValueError(f"expected targets of shape (1, {self._n_driven}), got {targets.shape}")
        if not np.all(np.isfinite(targets)):
            raise ValueError("non-finite joint targets refused (NaN or inf)")
        rig_rad = self._map(targets) if self._map is not None else targets
        now = time.monotonic()
        with self._port_failures():
            self._rearm_watchdog_after_silence(now)
            # The velocity limit holds in wall-clock time too: writes coming faster than dt move less.
            step_s = min(self._dt_s, max(now - self._last_write_s, 0.0))
            self._last_write_s = now
            goal = safe_targets(rig_rad, self._goal_rad[None], self.joints, step_s)[0]
            self._send(np.where(self._active, goal, self._goal_rad))

    @contextlib.contextmanager
    def _port_failures(self) -> Iterator[None]:
        """The serial port itself failing (adapter unplugged) is a BusError, not a traceback."""
        try:
            yield
        except _PORT_FAILURES as exc:
            raise BusError(f"serial port {self.port_name} failed: {exc}; adapter unplugged?") from None

    def _rearm_watchdog_after_silence(self, now_s: float) -> None:
        """After a silence as long as the bus watchdog the servos have stopped and ignore goals: re-arm them."""
        silent_s = now_s - self._last_write_s
        if not self.rig.bus.bus_watchdog_ms or silent_s < self.rig.bus.bus_watchdog_ms / 1000:
            return
        self._rearm()
        self._events.append(FaultEvent("", 0, "watchdog", Resource(0),
                                       f"no packet for {silent_s:.3f} s (bus watchdog {self.rig.bus.bus_watchdog_ms} "
                                       "ms): the servos stopped; watchdog re-armed"))
        _log.warning("host silent for %.3f s, longer than the bus watchdog: servos re-armed", silent_s)

    def _rearm(self) -> None:
        """Bus Watchdog 0 (which clears a fired one: it reads -1 until then), then the rig's period, on every
        servo in the group packets."""
        for i in np.flatnonzero(self._active):
            self._try(i, "Bus Watchdog", 0)
            self._try(i, "Bus Watchdog", self.rig.bus.bus_watchdog_ms // 20)

    def _send(self, goal_rad: np.ndarray) -> None:
        self._goal_rad = goal_rad
        if not self._active.any():
            return
        ticks = rad_to_ticks(goal_rad, self._zero, self._direction, self._ticks_per_rad)
        for i in np.flatnonzero(self._active):
            self._goal_write.changeParam(int(self._ids[i]), _le(int(ticks[i]), 4))
        if self._goal_write.txPacket() != 0:
            self.stats.comm_errors += 1

    def advance(self, dt_s: float) -> None:
        """Nothing to do: the servos' time moves by itself."""

    def read(self) -> JointState:
        """Measured rig joints (1, n_rig) rad and rad/s; faults: lost joint -> why.

        Also does the tick's fault work: per-servo probing after a failed group read,
        quarantine, re-probing, and one Hardware Error Status poll when one is due.
        """
        if self._port is not None and self._torque:
            with self._port_failures():
                if self._active.any() and self._group_read(deadline_s=self._last_write_s + self._dt_s) != 0:
                    self._probe_each()
                now = time.monotonic()
                self._reprobe(now)
                self._poll_health(now)
        return JointState(self._position_rad[None].copy(), self._velocity_rad_s[None].copy(),
                          {self.rig.joints[i].name: why for i, why in sorted(self._lost.items())})

    @property
    def goal_rad(self) -> np.ndarray:
        """The goals last sent, per rig joint (rad): what the servos are asked to reach."""
        return self._goal_rad.copy()

    def lost_resources(self) -> Resource:
        """Body resources served by joints that are quarantined or faulted now (to stop granting them)."""
        return self.rig.resources({self.rig.joints[i].name for i in self._lost})

    def fault_events(self) -> list[FaultEvent]:
        """Fault events since the last call (lost, recovered, hardware errors), oldest first."""
        events, self._events = self._events, []
        return events

    def status(self) -> str:
        """A short status for the live line: comm errors and lost joints."""
        lost = [self.rig.joints[i].name for i in sorted(self._lost)]
        return (f"{self.stats.comm_errors} comm errors, " + (f"lost: {', '.join(lost)}" if lost else "all joints ok"))

    # -- reading and fault handling ----------------------------------------------------------
    def _group_read(self, deadline_s: float | None = None) -> int:
        """One group read of Present Position, retried within the tick; 0 on success, else the SDK code."""
        tries = 0
        while True:
            result = self._fast_sync_read() if self._fast else self._state_read.txRxPacket()
            if result == 0:
                break
            self.stats.comm_errors += 1
            _log.debug("%s failed: %s", self.stats.read_mode, self._sdk.getTxRxResult(result))
            tries += 1
            if tries > self.rig.faults.retries or (deadline_s is not None and time.monotonic() >= deadline_s):
                return result
            self.stats.retries += 1
        now = time.monotonic()
        item = self._table[_POSITION]
        for i in np.flatnonzero(self._active):
            self._measured(i, _signed(self._state_read.getData(int(self._ids[i]), item.address, item.size)), now)
        return 0

    def _fast_sync_read(self) -> int:
        """GroupSyncRead.fastSyncRead, with a stale reply counted as corrupt rather than raised.

        dynamixel-sdk 4.1.0 takes any status packet for the fast read's reply; a late one from an
        earlier packet (its host gave up on it; the next transaction reads it first) has another ID,
        and the SDK then indexes an empty list (IndexError).
        """
        try:
            return self._state_read.fastSyncRead()
        except IndexError:
            return _COMM_RX_CORRUPT

    def _measured(self, i: int, position_ticks: int, now_s: float) -> None:
        """Store a position; velocity is its change since the last one (see the module docstring)."""
        j = self.rig.joints[i]
        position_rad = float(ticks_to_rad(position_ticks, j.zero_ticks, j.direction, j.model.ticks_per_rad))
        elapsed_s = now_s - self._measured_s[i]
        self._velocity_rad_s[i] = (position_rad - self._position_rad[i]) / elapsed_s if elapsed_s > 0 else 0.0
        self._position_rad[i], self._measured_s[i], self._silent_ticks[i] = position_rad, now_s, 0

    def _probe_each(self) -> None:
        """After a failed group read: read each servo alone to find the silent one(s); quarantine repeat offenders."""
        item = self._table[_POSITION]
        for i in np.flatnonzero(self._active):
            data, result, error = self._sdk.readTxRx(self._port, int(self._ids[i]), item.address, item.size)
            if result == 0 and len(data) == item.size:
                self._measured(i, int.from_bytes(bytes(data), "little", signed=True), time.monotonic())
                if error & tables.ALERT_BIT:
                    self._health_next_s = 0.0  # the alert bit says: read Hardware Error Status now
                continue
            self.stats.comm_errors += 1
            self._silent_ticks[i] += 1
            if self._silent_ticks[i] >= self.rig.faults.quarantine_after_ticks:
                self._quarantine(i)

    def _quarantine(self, i: int) -> None:
        self._drop(i)
        self._quarantined[i] = time.monotonic() + self.rig.faults.reprobe_every_s
        why = (f"no reply for {self._silent_ticks[i]} ticks: quarantined, re-probed every "
               f"{self.rig.faults.reprobe_every_s:g} s")
        self._lose(i, "lost", why)

    def _reprobe(self, now: float) -> None:
        """Ping one quarantined servo whose time has come; one that answers is set up and rejoins."""
        due = [i for i, t in self._quarantined.items() if t <= now]
        if not due:
            return
        i = due[0]
        self._quarantined[i] = now + self.rig.faults.reprobe_every_s
        j = self.rig.joints[i]
        if self._ping(i, tries=1) != j.model.number:
            _log.debug("%s (ID %d) still silent", j.name, j.servo_id)
            return
        try:
            self._configure(i)
            if i in self._quarantined:  # not if configuring found a latched hardware error (_fault ends that)
                self._join(i)
        except BusError as exc:
            _log.warning("%s answered again but could not be set up: %s", j.name, exc)
            return
        if self._active[i]:
            del self._quarantined[i], self._lost[i]
            self._events.append(FaultEvent(j.name, j.servo_id, "recovered", j.resource,
                                           "answers again: set up, torque on, easing back from where it is"))
            _log.warning("%s (ID %d) recovered", j.name, j.servo_id)

    def _poll_health(self, now: float) -> None:
        """Read one servo's Hardware Error Status .. Bus Watchdog when due; spread so each servo is read every
        poll period. A fired watchdog the host did not cause by a silence of its own (a reply late on the
        adapter, a stall timed short) re-arms every servo: they stopped, and refuse goals until then."""
        active = np.flatnonzero(self._active)
        if now < self._health_next_s or len(active) == 0:
            return
        self._health_next_s = now + self.rig.faults.hardware_error_poll_s / len(active)
        i = int(active[self._health_index % len(active)])
        self._health_index += 1
        first, last = self._table["Hardware Error Status"], self._table["Bus Watchdog"]
        length = last.address + last.size - first.address  # one read of 29 bytes rather than a second packet
        data, result, _ = self._sdk.readTxRx(self._port, int(self._ids[i]), first.address, length)
        if result != 0 or len(data) != length:
            self.stats.comm_errors += 1
            return
        bits, watchdog = data[0], data[-1]
        j = self.rig.joints[i]
        if self.rig.bus.bus_watchdog_ms and watchdog == tables.BUS_WATCHDOG_TRIPPED:
            self._rearm()
            lo, hi, _ = limits(self.joints)
            self._goal_rad = np.where(self._active, np.clip(self._position_rad, lo, hi), self._goal_rad)
            self._events.append(FaultEvent("", 0, "watchdog", Resource(0),
                                           f"{j.name}'s bus watchdog had fired without a host silence: the servos "
                                           "stopped; watchdog re-armed, easing on from where they are"))
            _log.warning("%s (ID %d): bus watchdog had fired unnoticed: servos re-armed", j.name, j.servo_id)
        if bits & _SHUTDOWN_ERRORS:
            self._fault(i, bits)
        elif bits & tables.HardwareError.INPUT_VOLTAGE and (i, int(tables.HardwareError.INPUT_VOLTAGE)) \
                not in self._warned:
            self._warned.add((i, int(tables.HardwareError.INPUT_VOLTAGE)))
            self._events.append(FaultEvent(j.name, j.servo_id, "input_voltage", Resource(0),
                                           "input voltage outside the servo's limits; check the supply"))
            _log.warning("%s (ID %d): input voltage error; check the supply", j.name, j.servo_id)

    def _fault(self, i: int, bits: int, at_start: bool = False) -> None:
        """Overload, overheating, shock or encoder error: torque off, joint faulted for the rest of the run."""
        self._try(i, "Torque Enable", 0)  # the servo's Shutdown setting may already have done it
        self._drop(i)
        self._quarantined.pop(i, None)
        names = [e.name.lower() for e in tables.HardwareError if e and bits & e and e & _SHUTDOWN_ERRORS]
        kind = names[0] if names else "hardware_error"
        when = "at start-up" if at_start else "while running"
        self._lose(i, kind, f"{' and '.join(names)} {when}: torque off; power-cycle or reboot the servo to clear it")

    def _drop(self, i: int) -> None:
        sid = self.rig.joints[i].servo_id
        if self._active[i]:
            self._goal_write.removeParam(sid)
            self._state_read.removeParam(sid)
        self._active[i] = False

    def _lose(self, i: int, kind: str, why: str) -> None:
        j = self.rig.joints[i]
        self._lost[i] = why
        self._events.append(FaultEvent(j.name, j.servo_id, kind, j.resource, why))
        _log.warning("%s (ID %d) %s: %s; it serves %s", j.name, j.servo_id, kind, why, ", ".join(labels(j.resource)))

    # -- plain packets ------------------------------------------------------------------------
    def _ping(self, i: int, tries: int | None = None) -> int | None:
        """The model number servo i reports, or None when it does not answer."""
        for _ in self._tries(tries or self.rig.faults.retries + 1):
            number, result, _ = self._sdk.ping(self._port, int(self._ids[i]))
            if result == 0:
                return number
            self.stats.comm_errors += 1
        return None

    def _tries(self, at_least: int) -> Iterator[int]:
        """1, 2, ...: at least ``at_least`` tries, and more until the start-up patience has passed."""
        start_s, n = time.monotonic(), 0
        while n < at_least or time.monotonic() - start_s < self._patience_s:
            n += 1
            yield n

    def _try(self, i: int, name: str, value: int) -> str | None:
        """Write one control-table item, with the configured retries.

        None when the servo acknowledged it, else why not: "no reply in N tries" (every try timed out
        or came back garbled) or the error it refused the write with ("access error", "data range error").
        """
        item = tables.control_table(self.rig.joints[i].model.name)[name]
        write = {1: self._sdk.write1ByteTxRx, 2: self._sdk.write2ByteTxRx, 4: self._sdk.write4ByteTxRx}[item.size]
        self._written[i] = True  # sent, whether or not it is answered: close owes this servo a torque off
        n = 0
        for n in self._tries(self.rig.faults.retries + 1):
            result, error = write(self._port, int(self._ids[i]), item.address, value & ((1 << 8 * item.size) - 1))
            if result == 0 and error & 0x7F == 0:
                return None
            if result != 0:
                self.stats.comm_errors += 1
            else:  # the servo refused: repeating will not change its mind
                return f"{tables.StatusError(error & 0x7F).name.lower().replace('_', ' ')} error"
        return f"no reply in {n} tries"

    def _must(self, i: int, name: str, value: int) -> None:
        if (why := self._try(i, name, value)) is not None:
            j = self.rig.joints[i]
            raise BusError(f"{j.name} (ID {j.servo_id}): " + (
                f"{why} to the write of {name} = {value}" if why.startswith("no reply")
                else f"refused the write of {name} = {value} ({why})"))

    def _must_read(self, i: int, name: str) -> int:
        j = self.rig.joints[i]
        item = tables.control_table(j.model.name)[name]
        n = 0
        for n in self._tries(self.rig.faults.retries + 1):
            data, result, _ = self._sdk.readTxRx(self._port, j.servo_id, item.address, item.size)
            if result == 0 and len(data) == item.size:
                return int.from_bytes(bytes(data), "little")
            self.stats.comm_errors += 1
        raise BusError(f"{j.name} (ID {j.servo_id}): no reply in {n} tries to the read of {name}")


def _signed(value: int, bits: int = 32) -> int:
    return value - (1 << bits) if value >= 1 << (bits - 1) else value


def _le(value: int, size: int) -> list[int]:
    return list((value & ((1 << 8 * size) - 1)).to_bytes(size, "little"))


def _named(joints: list[RigJoint]) -> str:
    return ", ".join(f"{j.name} (ID {j.servo_id})" for j in joints)


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold off SIGINT and SIGTERM (main thread only) so a second Ctrl-C cannot cut torque-off short."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
