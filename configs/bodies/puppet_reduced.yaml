# The simulated puppet's body (issue 13): the canonical skeleton with its spine in three joints.
#
# Used by:  amble run --backend sim   (the default; --body puppet drives the full 88-DOF skeleton instead)
#
# pybullet's step costs about the square of the number of motors (bench/bench_sim.py), and 51 of the
# canonical skeleton's 88 DOFs (configs/bodies/puppet.yaml) are its 17 spine joints x 3. This body
# keeps every other joint exactly (legs, feet, pelvis: where the feet land; arms, clavicles, neck, head)
# and merges each chain below into one joint. Like a servo rig's joints (configs/rigs/), each DOF of a
# merged joint is driven from the canonical skeleton as
#     angle_rad = sum(canonical_rad of the same DOF of each joint in the chain)
# (scale 1, offset 0 rad); its limits and velocity limit are the sums of theirs (what the canonical
# motion can ask of it, never more). It sits where the first joint of its chain does, and its link carries
# the chain's torso slabs and masses where they are at rest (configs/bodies/puppet_physique.yaml), so the
# body looks the same and at rest every joint is exactly where the canonical skeleton puts it.
#
#   body     the canonical skeleton the chains are taken from (configs/bodies/)
#   merge    merged joint name -> its chain of canonical joints, bottom to top, each the child of the one
#            before and with the same DOFs (names, axes, signs); the merged DOFs are NAME_yaw, NAME_pitch, ...
body: puppet

merge:
  spine_lower: [spine0, spine1, spine2, spine3]      # the lower N - i = 4, which counter-rotate the pelvis (paper 4.2.3)
  spine_middle: [spine4, spine5, spine6, spine7, spine8, spine9]   # the upper 13, which carry the style's torso rotation, in two
  spine_upper: [spine10, spine11, spine12, spine13, spine14, spine15, spine16]
