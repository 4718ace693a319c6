# A city sidewalk (issue 5; the paper's Figure 1): pedestrians walk it both ways past a kiosk,
# a bench and a sign, things that draw a look-around glance. World metres: x along the
# sidewalk, y across it (the road on -y, shops on +y), z up; angles in degrees; colours RGBA 0..1.
physics_hz: 60                # a crowd trades physics steps for speed (the puppet's default is 240). Ten walkers'
                              # stance feet slide 1.1 mm/s at 60 Hz, 0.5 at 120, 2.8 at 30 (SimBackend.slip(); the
                              # bound is 10 mm/s; bench/bench_sim.py). Not 30, though within the bound: it allows only
                              # tick rates dividing 30 Hz, and the arms trail their targets twice as far (99th
                              # percentile 0.093 rad, against 0.051 at 60; the same benchmark)
ground: {size: [120.0, 60.0], color: [0.45, 0.52, 0.38, 1.0]}   # the verge beyond everything

strips:                       # boxes on the ground, not look targets: centre [x, y], size [x, y], height (m, default 0.004)
  walkway: {at: [0.0, 0.0], size: [120.0, 4.0], color: [0.72, 0.71, 0.68, 1.0]}
  curb: {at: [0.0, -2.1], size: [120.0, 0.2], height: 0.12, color: [0.58, 0.57, 0.55, 1.0]}
  road: {at: [0.0, -6.0], size: [120.0, 7.6], color: [0.30, 0.31, 0.33, 1.0]}
  lane_mark: {at: [0.0, -6.0], size: [120.0, 0.12], height: 0.006, color: [0.92, 0.90, 0.80, 1.0]}
  shop_floor: {at: [0.0, 3.0], size: [120.0, 2.0], color: [0.64, 0.60, 0.55, 1.0]}
  sky: {at: [0.0, 40.0], size: [160.0, 1.0], height: 40.0, color: [0.62, 0.78, 0.92, 1.0]}  # a far backdrop

objects:                      # look-around targets, by name; parts are boxes [x, y, z] m at [x, y, z] from `at`
  kiosk:                      # a newsstand with a striped awning
    at: [2.5, 3.1]
    look_at: [0.0, -0.4, 1.4] # where a glance goes, from `at`
    parts:
      - {box: [1.8, 1.2, 1.1], at: [0.0, 0.0, 0.55], color: [0.16, 0.36, 0.22, 1.0]}
      - {box: [1.8, 0.1, 0.9], at: [0.0, 0.55, 1.55], color: [0.16, 0.36, 0.22, 1.0]}
      - {box: [1.7, 0.5, 0.06], at: [0.0, -0.3, 1.14], color: [0.95, 0.93, 0.85, 1.0]}
      - {box: [2.1, 1.5, 0.1], at: [0.0, -0.1, 2.05], color: [0.80, 0.18, 0.16, 1.0]}
      - {box: [2.1, 0.08, 0.3], at: [0.0, -0.85, 1.9], color: [0.95, 0.93, 0.85, 1.0]}
  bench:                      # a park bench facing the walkway
    at: [-4.5, 2.5]
    look_at: [0.0, 0.0, 0.6]
    parts:
      - {box: [1.8, 0.45, 0.06], at: [0.0, 0.0, 0.45], color: [0.55, 0.36, 0.20, 1.0]}
      - {box: [1.8, 0.06, 0.4], at: [0.0, 0.22, 0.75], color: [0.55, 0.36, 0.20, 1.0]}
      - {box: [0.06, 0.4, 0.45], at: [-0.8, 0.0, 0.22], color: [0.15, 0.15, 0.16, 1.0]}
      - {box: [0.06, 0.4, 0.45], at: [0.8, 0.0, 0.22], color: [0.15, 0.15, 0.16, 1.0]}
  sign:                       # a poster on a pole
    at: [8.5, 2.4]
    look_at: [0.0, 0.0, 2.0]
    parts:
      - {box: [0.08, 0.08, 2.6], at: [0.0, 0.0, 1.3], color: [0.25, 0.25, 0.27, 1.0]}
      - {box: [1.1, 0.06, 0.8], at: [0.0, -0.05, 2.1], color: [0.98, 0.78, 0.10, 1.0]}
      - {box: [0.8, 0.07, 0.2], at: [0.0, -0.06, 2.2], color: [0.12, 0.20, 0.55, 1.0]}
  shops:                      # the shop fronts behind, a backdrop
    at: [0.0, 5.0]
    look_at: [0.0, -1.0, 1.8]
    parts:
      - {box: [24.0, 1.0, 4.0], at: [-14.0, 0.0, 2.0], color: [0.70, 0.55, 0.45, 1.0]}
      - {box: [10.0, 1.0, 5.0], at: [3.0, 0.0, 2.5], color: [0.82, 0.80, 0.72, 1.0]}
      - {box: [3.0, 0.1, 2.0], at: [1.0, -0.55, 1.4], color: [0.35, 0.45, 0.55, 1.0]}
      - {box: [3.0, 0.1, 2.0], at: [5.0, -0.55, 1.4], color: [0.35, 0.45, 0.55, 1.0]}
      - {box: [24.0, 1.0, 3.6], at: [20.0, 0.0, 1.8], color: [0.62, 0.64, 0.70, 1.0]}

pedestrians:                  # one start slot per pedestrian, in agent order: [x, y] m and heading
  slots:
    - {at: [-6.0, -1.1], heading_deg: 0}      # agents 0 and 1 walk side by side
    - {at: [-6.0, -0.35], heading_deg: 0}
    - {at: [7.0, 1.0], heading_deg: 180}      # oncoming
    - {at: [-7.6, -0.75], heading_deg: 0}
    - {at: [9.0, 0.35], heading_deg: 180}     # oncoming
    - {at: [-9.0, -1.2], heading_deg: 0}
  repeat_back_m: 4.0          # pedestrians past the last slot reuse the slots this much further back each round
  clothes:                    # cycled over the pedestrians (surfaces of configs/bodies/puppet_physique.yaml)
    - {shirt: [0.90, 0.55, 0.10], trousers: [0.20, 0.25, 0.45]}
    - {shirt: [0.30, 0.45, 0.80], trousers: [0.25, 0.25, 0.28], hair: [0.55, 0.40, 0.20]}
    - {shirt: [0.75, 0.20, 0.25], trousers: [0.15, 0.15, 0.18], skin: [0.62, 0.45, 0.33]}
    - {shirt: [0.30, 0.62, 0.40], trousers: [0.45, 0.38, 0.28], hair: [0.10, 0.08, 0.07]}
    - {shirt: [0.92, 0.92, 0.90], trousers: [0.30, 0.30, 0.55], skin: [0.45, 0.32, 0.24]}
    - {shirt: [0.55, 0.35, 0.65], trousers: [0.22, 0.22, 0.22], hair: [0.75, 0.70, 0.60]}

crowd:                        # the pedestrians' navigation (JuPedSim) and their flow along the walkway
  model: anticipation_velocity  # JuPedSim's collision-free anticipation velocity model (Xu et al. 2021), or
                              # collision_free_speed (Tordeux et al. 2016); measured with 20 pedestrians over
                              # 60 s: the bodies kept 0.49 m apart (anticipation) against 0.34 m
  walkable: [[-30.0, -1.95], [30.0, -1.95], [30.0, 1.95], [-30.0, 1.95]]   # polygon [x, y] m: the walkway
  radius_m: 0.3               # m; the room each pedestrian keeps around its centre (shoulders and a margin
                              # for the body's lag behind its navigation)
  time_gap_s: 1.06            # s; how far behind the person ahead one keeps walking (JuPedSim's default)
  reaction_time_s: 0.3        # s; how quickly one's walking direction follows what one wants (anticipation
                              # model only; JuPedSim's default 0.3)
  clearance_m: 0.8            # m; a newcomer appears no closer than 2 radii + this to
                              # anyone, so the bodies have room to follow their navigation apart
  start_spacing_m: 2.0        # m; the first people stand at least this far apart (none meets another head-on
                              # in its first second)
  ends:                       # where people come in (on the `enter` segment) and leave (in the `exit` polygon);
                              # a newcomer comes in at an end by `share` and leaves at another. The crowd keeps
                              # --agents people on the walkway: one who leaves is replaced at once, where there
                              # is room, by a newcomer drawn from `mix`
    west:
      enter: [[-28.0, -1.5], [-28.0, 1.5]]
      exit: [[-30.0, -1.95], [-28.6, -1.95], [-28.6, 1.95], [-30.0, 1.95]]
      share: 1.0
    east:
      enter: [[28.0, -1.5], [28.0, 1.5]]
      exit: [[28.6, -1.95], [30.0, -1.95], [30.0, 1.95], [28.6, 1.95]]
      share: 1.0
  mix: {neutral: 2, random: 2, happy: 1, sad: 1, worried: 1, angry: 1, tired: 1, bored: 1, speaker: 1, listener: 1}
                              # newcomers' presets by weight (configs/agents/; random: a member of the public,
                              # every parameter drawn); the first people are --agent's
  follow:                     # how each body's walk is steered after its JuPedSim agent
    position_gain_s: 0.6      # s; a body d m behind walks d / this m/s faster (ahead: slower)
    aim_ahead_s: 0.8          # s; it heads for where its agent will be this much later
    turn_time_s: 0.4          # s; a heading error of e rad asks for a turn of e / this rad/s
    lead_m: 0.2               # m; the agent walks at its body's pace while at most this far ahead of it,
    hold_m: 0.4               # m; slowing to a stop over this much more (so the two stay together),
    turning_pace: 0.3         # and while the body turns toward it, it walks at cos(heading error) of its pace,
                              # at least this share: it sidesteps no faster than a body can follow, so the others
                              # avoid where the body is (measured, 40 pedestrians for 60 s, 4 seeds: closest
                              # pelvis centres 0.37 m with it, 0.10 m without)

camera:                       # follows the pedestrians walking +x (the group); the oncoming ones pass through
  fps: 15                     # video frames per second (below the control rate keeps rendering cheap)
  size: [640, 480]            # pixels, unless --render-size is given
  azimuth_deg: -70            # direction from the followed point to the eye, from +x toward +y: the road side
  elevation_deg: 14
  distance_m: [6.0, 22.0]     # at least, at most: as far as needed to hold the group in view
  margin_m: 2.0
  target_height_m: 0.9
  fov_deg: 40                 # vertical
  smoothing_s: 0.4            # the camera eases after the group with this time constant
  follow_heading_deg: 0       # follow the pedestrians heading within 90 degrees of this (omit: all of them)
  min_figure_px: 150          # no farther than keeps the farthest of them this tall as a 1.8 m person (a walking
                              # puppet measures about 12% less: 130 px or more); some ahead may leave the shot
