# The walk beyond the emotion styles (paper §4.2.3, §3.3): how the rest of the agent model
# shapes it, how it steers and stops, and how the upper body idles.
#
# modulation: each entry scales one number of the agent's blended style (configs/styles/)
#   by exp(sum over agent parameters of weight * parameter), as configs/modulation.yaml
#   does for rates: a weight w multiplies it by e**w when its parameter is at 1.
#   Parameters: happy, sad, angry, fear, tiredness, boredom, itch_head, itch_body,
#   speaking, listening. Illustrative values, chosen to follow the paper's text and
#   common observation (tired walkers are slower, swing their arms less, slouch).
#     cadence_hz      steps per second
#     step_length_m   length of one step
#     lift_m          how high the swing foot rises
#     arm_swing       amplitude of the swinging part of the arm and trunk style curves
# posture_rad: added to the style's posture, rad per unit parameter (positive bends forward
#   or looks down): neck_pitch, head_pitch, upper_spine_pitch (a slouch, spread over the
#   upper spine).
modulation:
  cadence_hz:    {tiredness: -0.22, boredom: -0.08, listening: -0.10, speaking: -0.05}
  step_length_m: {tiredness: -0.18, boredom: -0.06, listening: -0.08}
  lift_m:        {tiredness: -0.40, boredom: -0.15}
  arm_swing:     {tiredness: -0.80, boredom: -0.30, listening: -0.40, speaking: 0.25}
posture_rad:
  neck_pitch:        {tiredness: 0.10, boredom: 0.05, listening: 0.05}
  head_pitch:        {tiredness: 0.08, boredom: 0.04}
  upper_spine_pitch: {tiredness: 0.12, boredom: 0.04}

# steering: the walk follows a desired speed and turn rate that may change every tick
# (Runtime.steer, a scene's crowd navigation). Left unset, an agent walks at its style's
# own pace (cadence x step length) straight ahead.
steering:
  acceleration_m_s2: 0.7   # m/s^2; how fast the walking speed rises to the desired speed
  deceleration_m_s2: 2.0   # m/s^2; how fast it falls to it: a pedestrian brakes within a step or two,
                           # so one that follows a crowd's navigation stops short of the person ahead
  max_speed_m_s: 2.0       # m/s; a faster request is clamped
  max_turn_rad_s: 1.2      # rad/s; a faster turn request is clamped
  cadence_exponent: 0.5    # cadence = style cadence * (speed / style speed) ** exponent; the
                           # step length makes up the rest of the speed
  cadence_range: [0.55, 1.35]  # times the style's cadence, at least and at most
  max_step_ratio: 1.3      # the longest step, times the style's step length
  stop_below_m_s: 0.03     # m/s; asked to go slower than this, the agent stops with both feet down
  max_swing_ratio: 1.3     # the arm and pelvis swing grow with speed up to this many times the style's
  restyle_s: 0.8           # s; time constant with which a new style's cadence and step length take over

# idle: what the upper body does whatever the gait, standing included.
idle:
  breath_hz: 0.25          # breaths per second
  breath_rad: 0.015        # upper-spine pitch amplitude of a breath, rad
