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
# motion can ask of it, never more). It sits at the middle of its chain (there one turn moves the body
# above as the chain's spread turn does: during a walk the hands and head stay within 8 mm of the canonical
# skeleton's, against 28 mm with the joint at the chain's foot), and its link carries the chain's torso
# slabs and masses where they are at rest (configs/bodies/puppet_physique.yaml), so the body looks the
# same and at rest every joint the two share is exactly where the canonical skeleton puts it.
# Three spine joints, measured against two and four (bare step of one puppet; farthest hand or head from
# the canonical skeleton's during a walk): 2 joints 815 us, 16.5 mm; 3 joints 858 us, 7.7 mm; 4 joints
# 914 us, 4.8 mm; the full 88-DOF skeleton 1879 us (plain scene, before its scenery was merged).
#
#   body     the canonical skeleton the chains are taken from (configs/bodies/)
#   merge    merged joint name -> its chain of canonical joints, bottom to top, each the child of the one
#            before and with the same DOFs (names, axes, signs); the merged DOFs are NAME_yaw, NAME_pitch, ...
body: puppet

merge:                        # the lower N - i = 4 joints counter-rotate the pelvis (paper 4.2.3); the upper 13
                              # carry the style's torso rotation, here in two
  spine_lower: [spine0, spine1, spine2, spine3]
  spine_middle: [spine4, spine5, spine6, spine7, spine8, spine9]
  spine_upper: [spine10, spine11, spine12, spine13, spine14, spine15, spine16]
