# The puppet's physical dress for the simulator (sim/urdf.py turns it and the skeleton into a URDF).
#
# The skeleton itself (joints, DOFs, their limits and velocity limits) is configs/bodies/puppet.yaml;
# this file adds what only a simulated body needs: shapes a person recognises, masses, motor effort
# and gains. Sizes and points are metres for a body reference_height_m tall, in the segment's frame
# (x forward, y left, z up, arms and legs hanging); they are scaled to the skeleton's height_m.
# Segments named l_* are mirrored to r_* (y negated). A segment's shapes ride on the link after the
# last DOF of that joint; the DOFs before it are chained through light links.
body: puppet                  # the skeleton this dresses (configs/bodies/puppet.yaml)
reference_height_m: 1.75
mass_kg: 70.0                 # whole body; segment masses below are fractions of it (after Winter)
light_link_kg: 0.02           # each intermediate link of a multi-DOF joint (no shape)
physics_hz: 240               # physics steps per second; the control period must be a whole number of steps

motor:                        # pybullet POSITION_CONTROL, per DOF
  position_gain: 0.3          # Kp: fraction of the position error corrected per physics step, for every joint not
                              # listed below; 0.4 and above make the 51-DOF spine ring past its limits under fast
                              # whole-body moves, and at 0.5 the reduced body's head overshoots its velocity limit
                              # (measured: the conformance check)
  position_gain_per_joint:    # Kp of these joints (l_* mirrored): the chain from the walk's kinematic base to the
    pelvis: 0.9               # stance foot. A lagging pelvis or leg drags the planted foot along with the base: ten
    l_hip: 0.9                # walkers on the sidewalk at 120 Hz physics slid 13.3 mm/s with 0.3 here, 0.5 mm/s
    l_knee: 0.9               # with 0.9 (measured; legs alone at 0.9 left 16 mm/s: the pelvis's three DOFs
    l_ankle: 0.9              # carry the legs)
  velocity_gain: 1.0          # Kd
  limit_margin_rad: 0.005     # targets stay this far inside the joint limits: a motor holding a joint exactly on
                              # its limit fights pybullet's limit constraint, and the spine whips past (measured)
effort_nm:                    # maximum motor torque per DOF of each joint, N m; safety: the motor never pushes harder.
                              # A puppet's, not a person's: each of the 17 spine joints carries the whole upper
                              # body, and at a third of these the spine folds past its limits (measured)
  pelvis: 1800.0
  spine: 1200.0               # every spine joint
  neck: 240.0
  head: 120.0
  l_clavicle: 720.0           # the arms swinging at full speed yank the shoulder girdle
  l_shoulder: 270.0
  l_elbow: 150.0
  l_wrist: 45.0
  l_hip: 1200.0
  l_knee: 1200.0
  l_ankle: 600.0

colors:                       # RGBA of each surface; scenes give pedestrians their own clothes
  skin: [0.87, 0.69, 0.56, 1.0]
  hair: [0.22, 0.15, 0.10, 1.0]
  shirt: [0.25, 0.45, 0.75, 1.0]
  trousers: [0.20, 0.22, 0.28, 1.0]
  shoes: [0.12, 0.10, 0.09, 1.0]
  eyes: [0.05, 0.05, 0.05, 1.0]

torso:                        # one slab on every spine link, from its joint to the next one (the last to the neck)
  mass: 0.355                 # fraction of mass_kg, shared evenly
  color: shirt
  extra_top_m: 0.02           # the top slab reaches this far past the neck joint (the base of the neck)
  profile:                    # [fraction along the spine, depth_m, width_m], interpolated linearly
    - [0.0, 0.19, 0.31]
    - [0.35, 0.17, 0.28]
    - [0.8, 0.21, 0.33]
    - [1.0, 0.17, 0.30]

segments:                     # per joint: mass fraction and shapes; shape kinds box (size, at),
                              # capsule (radius, from, to) and sphere (radius, at); visual_only: not collided
  pelvis:
    mass: 0.142
    shapes:
      - {box: [0.19, 0.32, 0.17], at: [0.0, 0.0, -0.02], color: trousers}
  neck:
    mass: 0.010
    shapes:
      - {capsule: 0.048, from: [0.0, 0.0, 0.0], to: [0.0, 0.0, 0.085], color: skin}
  head:
    mass: 0.071
    shapes:
      - {capsule: 0.092, from: [0.005, 0.0, 0.075], to: [0.005, 0.0, 0.125], color: skin}
      - {sphere: 0.094, at: [-0.012, 0.0, 0.138], color: hair, visual_only: true}
      - {box: [0.035, 0.026, 0.045], at: [0.098, 0.0, 0.093], color: skin, visual_only: true}
      - {sphere: 0.013, at: [0.086, 0.034, 0.122], color: eyes, visual_only: true}
      - {sphere: 0.013, at: [0.086, -0.034, 0.122], color: eyes, visual_only: true}
  l_clavicle:
    mass: 0.010
    shapes:
      - {capsule: 0.05, from: [0.0, 0.03, -0.012], to: [-0.009, 0.19, -0.012], color: shirt}
  l_shoulder:                 # upper arm, short sleeve
    mass: 0.028
    shapes:
      - {capsule: 0.047, from: [0.0, 0.0, -0.01], to: [0.0, 0.0, -0.18], color: shirt}
      - {capsule: 0.040, from: [0.0, 0.0, -0.17], to: [0.0, 0.0, -0.32], color: skin}
  l_elbow:                    # forearm
    mass: 0.016
    shapes:
      - {capsule: 0.036, from: [0.0, 0.0, 0.0], to: [0.0, 0.0, -0.245], color: skin}
  l_wrist:                    # hand, palm facing the thigh
    mass: 0.006
    shapes:
      - {box: [0.085, 0.032, 0.16], at: [0.0, 0.0, -0.085], color: skin}
  l_hip:                      # thigh
    mass: 0.100
    shapes:
      - {capsule: 0.078, from: [0.0, 0.0, -0.02], to: [0.0, 0.0, -0.42], color: trousers}
  l_knee:                     # shank
    mass: 0.0465
    shapes:
      - {capsule: 0.056, from: [0.0, 0.0, 0.0], to: [0.0, 0.0, -0.40], color: trousers}
  l_ankle:                    # foot, sole on the ground when the ankle is at the walk's ankle height
    mass: 0.0145
    shapes:
      - {box: [0.25, 0.10, 0.06], at: [0.07, 0.0, -0.038], color: shoes}
