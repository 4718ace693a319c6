# An upper-body servo rig: 14 ROBOTIS X-series servos on one Protocol 2.0 bus.
#
# Try it without hardware:  amble run --backend dynamixel --rig upper_body_xl430 --port emulated
# On hardware:               amble run --backend dynamixel --rig upper_body_xl430 --port /dev/ttyUSB0
#
# Angles are the canonical skeleton's (configs/bodies/puppet.yaml): radians, a positive
# angle is the anatomical flexion / abduction / elevation / protraction, the same on
# both sides. Each rig joint is driven as
#     angle_rad = sum(scale * canonical_rad for canonical, scale in from) + offset_rad
# a canonical joint the runtime does not drive counts as 0 rad.
# The servo sees
#     goal_ticks = model zero (2048) + zero_offset_ticks + direction * angle_rad * 4096 / (2 pi)
#
# Per joint (every field is required):
#   id                    servo ID on the bus, 0..252, unique. Safety: a wrong ID moves the wrong limb.
#   model                 xl430_w250 or xm430_w350 (the SDK's control-table names); checked against
#                         the model number the servo reports at start-up, which refuses a mismatch.
#   direction             +1 or -1: -1 when the servo is mounted so its positive turn is the
#                         joint's negative angle (the mirrored side, usually).
#   zero_offset_ticks     ticks, added to the model's zero (2048): the calibration that puts the
#                         joint's 0 rad where the skeleton's rest is. Safety: a wrong offset shifts
#                         every limit by the same amount. Calibrate with torque off: hold the joint
#                         at 0 rad, read Present Position, offset = reading - 2048. (The shipped 0s
#                         are for a rig assembled with every horn centred.)
#   min_rad, max_rad      position limits, rad. Every target is clamped to them, and they are
#                         written to the servo's own Min/Max Position Limit so it refuses to go
#                         further even if the host misbehaves. Must fit in the servo's 0..4095 ticks.
#   max_velocity_rad_s    rad/s: no target moves the joint faster (host rate limit), and the
#                         servo's Profile Velocity caps it again on the servo.
#   max_acceleration_rad_s2   rad/s^2: the servo's Profile Acceleration (soft starts and stops).
#   rest_rad              rad, within the limits: where start-up leaves from and close eases to
#                         before torque goes off, so choose a pose that is safe unpowered.
#   resource              the body resource (head, left_arm, right_arm, upper_torso) this joint
#                         serves: when the joint is lost, actions needing it are no longer granted.
#   from                  canonical joint -> scale: the mapping from the canonical skeleton.
#   offset_rad            rad, added after the mapping.
body: puppet                  # the canonical skeleton the `from` names refer to (configs/bodies/)

bus:
  port: /dev/ttyUSB0          # serial device of the USB adapter (U2D2); `amble run --port` overrides
  baud_bps: 1000000           # bit/s the servos are set to. Factory default is 57600, which with the
                              # factory 500 us return delay caps a 14-servo loop near 16 Hz: set 1 Mbps
                              # once with ROBOTIS Dynamixel Wizard (`amble bus scan` shows what answers).
                              # `--baud` overrides.
  factory_baud_bps: 57600     # bit/s, only named in the hint printed when no servo answers
  protocol: 2.0               # Dynamixel protocol version; only 2.0 is supported
  return_delay_us: 0          # us, written to every servo's Return Delay Time (EEPROM, 2 us steps)
                              # at start-up; 0 leaves the whole tick for the next packet
  bus_watchdog_ms: 100        # ms, multiple of 20, 0 = off. Safety: a servo that hears no packet for
                              # this long stops where it is (a crashed host cannot leave it chasing a goal)
  latency_ms: 4               # ms of USB adapter latency allowed for in each packet timeout; keep the
                              # adapter's latency_timer at 1 ms (start-up warns when it is higher)

faults:
  retries: 2                  # extra tries of a failed group read within one tick's budget
  quarantine_after_ticks: 3   # ticks in a row a servo may fail to answer before it is quarantined:
                              # its joint is reported lost and the rest of the rig keeps running
  reprobe_every_s: 1.0        # s between pings of a quarantined servo; one that answers is set up
                              # again and eased back from where it is
  hardware_error_poll_s: 0.5  # s between reads of each servo's Hardware Error Status (group reads
                              # drop the error byte). Overload, overheating, electrical shock or an
                              # encoder error: torque off on that servo, joint marked faulted. The
                              # same read takes Bus Watchdog: one that fired unnoticed is re-armed.
  startup_patience_s: 1.0     # s: at start-up, on a bus where servos answer, a packet that gets no
                              # reply is sent again until this long has passed (the retries above
                              # are always made), so a host that stalls does not refuse to start.
                              # A port where no servo answers a ping fails at once.

close:
  timeout_s: 4.0              # s: the longest close may ease towards rest; torque goes off after it
                              # whether or not rest was reached
  tolerance_rad: 0.05         # rad: rest counts as reached within this

joints:
  torso_yaw:
    id: 1
    model: xm430_w350
    direction: 1
    zero_offset_ticks: 0
    min_rad: -0.8
    max_rad: 0.8
    max_velocity_rad_s: 1.2
    max_acceleration_rad_s2: 6.0
    rest_rad: 0.0
    resource: upper_torso
    from: {spine0_yaw: 1.0, spine1_yaw: 1.0, spine2_yaw: 1.0, spine3_yaw: 1.0, spine4_yaw: 1.0,
           spine5_yaw: 1.0, spine6_yaw: 1.0, spine7_yaw: 1.0, spine8_yaw: 1.0, spine9_yaw: 1.0,
           spine10_yaw: 1.0, spine11_yaw: 1.0, spine12_yaw: 1.0, spine13_yaw: 1.0, spine14_yaw: 1.0,
           spine15_yaw: 1.0, spine16_yaw: 1.0}
    offset_rad: 0.0
  torso_pitch:
    id: 2
    model: xm430_w350
    direction: 1
    zero_offset_ticks: 0
    min_rad: -0.3
    max_rad: 0.6
    max_velocity_rad_s: 0.8
    max_acceleration_rad_s2: 4.0
    rest_rad: 0.0
    resource: upper_torso
    from: {spine0_pitch: 1.0, spine1_pitch: 1.0, spine2_pitch: 1.0, spine3_pitch: 1.0, spine4_pitch: 1.0,
           spine5_pitch: 1.0, spine6_pitch: 1.0, spine7_pitch: 1.0, spine8_pitch: 1.0, spine9_pitch: 1.0,
           spine10_pitch: 1.0, spine11_pitch: 1.0, spine12_pitch: 1.0, spine13_pitch: 1.0, spine14_pitch: 1.0,
           spine15_pitch: 1.0, spine16_pitch: 1.0}
    offset_rad: 0.0
  neck_pan:
    id: 3
    model: xl430_w250
    direction: 1
    zero_offset_ticks: 0
    min_rad: -1.2
    max_rad: 1.2
    max_velocity_rad_s: 3.0
    max_acceleration_rad_s2: 15.0
    rest_rad: 0.0
    resource: head
    from: {neck_yaw: 1.0, head_yaw: 1.0}
    offset_rad: 0.0
  neck_tilt:
    id: 4
    model: xl430_w250
    direction: 1
    zero_offset_ticks: 0
    min_rad: -0.6
    max_rad: 0.8
    max_velocity_rad_s: 2.5
    max_acceleration_rad_s2: 12.0
    rest_rad: 0.0
    resource: head
    from: {neck_pitch: 1.0, head_pitch: 1.0}
    offset_rad: 0.0
  l_clavicle:
    id: 5
    model: xl430_w250
    direction: 1
    zero_offset_ticks: 0
    min_rad: -0.15
    max_rad: 0.45
    max_velocity_rad_s: 1.5
    max_acceleration_rad_s2: 8.0
    rest_rad: 0.0
    resource: left_arm
    from: {l_clavicle_roll: 1.0}
    offset_rad: 0.0
  l_shoulder_pitch:
    id: 6
    model: xm430_w350
    direction: 1
    zero_offset_ticks: 0
    min_rad: -1.0
    max_rad: 2.6
    max_velocity_rad_s: 3.0
    max_acceleration_rad_s2: 12.0
    rest_rad: 0.0
    resource: left_arm
    from: {l_shoulder_pitch: 1.0}
    offset_rad: 0.0
  l_shoulder_roll:
    id: 7
    model: xm430_w350
    direction: 1
    zero_offset_ticks: 0
    min_rad: -0.2
    max_rad: 2.0
    max_velocity_rad_s: 3.0
    max_acceleration_rad_s2: 12.0
    rest_rad: 0.0
    resource: left_arm
    from: {l_shoulder_roll: 1.0}
    offset_rad: 0.0
  l_upper_arm_yaw:
    id: 8
    model: xl430_w250
    direction: 1
    zero_offset_ticks: 0
    min_rad: -1.2
    max_rad: 1.2
    max_velocity_rad_s: 3.0
    max_acceleration_rad_s2: 15.0
    rest_rad: 0.0
    resource: left_arm
    from: {l_shoulder_yaw: 1.0}
    offset_rad: 0.0
  l_elbow:
    id: 9
    model: xl430_w250
    direction: 1
    zero_offset_ticks: 0
    min_rad: 0.0
    max_rad: 2.3
    max_velocity_rad_s: 4.0
    max_acceleration_rad_s2: 20.0
    rest_rad: 0.1
    resource: left_arm
    from: {l_elbow_pitch: 1.0}
    offset_rad: 0.0
  r_clavicle:
    id: 10
    model: xl430_w250
    direction: -1
    zero_offset_ticks: 0
    min_rad: -0.15
    max_rad: 0.45
    max_velocity_rad_s: 1.5
    max_acceleration_rad_s2: 8.0
    rest_rad: 0.0
    resource: right_arm
    from: {r_clavicle_roll: 1.0}
    offset_rad: 0.0
  r_shoulder_pitch:
    id: 11
    model: xm430_w350
    direction: -1
    zero_offset_ticks: 0
    min_rad: -1.0
    max_rad: 2.6
    max_velocity_rad_s: 3.0
    max_acceleration_rad_s2: 12.0
    rest_rad: 0.0
    resource: right_arm
    from: {r_shoulder_pitch: 1.0}
    offset_rad: 0.0
  r_shoulder_roll:
    id: 12
    model: xm430_w350
    direction: -1
    zero_offset_ticks: 0
    min_rad: -0.2
    max_rad: 2.0
    max_velocity_rad_s: 3.0
    max_acceleration_rad_s2: 12.0
    rest_rad: 0.0
    resource: right_arm
    from: {r_shoulder_roll: 1.0}
    offset_rad: 0.0
  r_upper_arm_yaw:
    id: 13
    model: xl430_w250
    direction: -1
    zero_offset_ticks: 0
    min_rad: -1.2
    max_rad: 1.2
    max_velocity_rad_s: 3.0
    max_acceleration_rad_s2: 15.0
    rest_rad: 0.0
    resource: right_arm
    from: {r_shoulder_yaw: 1.0}
    offset_rad: 0.0
  r_elbow:
    id: 14
    model: xl430_w250
    direction: -1
    zero_offset_ticks: 0
    min_rad: 0.0
    max_rad: 2.3
    max_velocity_rad_s: 4.0
    max_acceleration_rad_s2: 20.0
    rest_rad: 0.1
    resource: right_arm
    from: {r_elbow_pitch: 1.0}
    offset_rad: 0.0
