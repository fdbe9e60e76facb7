# Thesis set-up 1 (§5.4.1, Fig. 5.8): three arms around the pack with a two-finger gripper, a suction gripper and
# an impact wrench, bins and cameras watching the scene. Cell frame: origin on the floor, z up (metres).
name: setup1
title: "Set-up 1: iiwa + Schunk gripper, UR10e + VG10 suction, UR10e + impact wrench"
description: >-
  Pack-level cell: the pack lies on a 0.2 m platform; the impact-wrench UR10e works from the +y side, the suction
  UR10e on a 0.4 m pedestal from the -y side (covers, modules, sorting with the test bed), the iiwa with the 40 N
  Schunk gripper from the front (fasteners, bus bars).
pack_pose: {pos_m: [0, 0, 0.2]}
platform_size_m: [1.7, 1.3, 0.2]
arms:
  - id: ur_wrench
    robot: ur10e
    base: {pos_m: [0.33, 0.95, 0.2], rpy_deg: [0, 0, 0]}
    tool: impact_wrench
    camera: {pos_m: [0.055, 0.0, -0.075], look_at_m: [0.0, 0.0, 0.04], up_m: [1, 0, 0]}
    q_home: [-1.508, -1.158, -1.655, -1.9, 1.571, -3.079]   # TCP 0.85 m high, pointing down, over the pack
  - id: ur_suction
    robot: ur10e
    base: {pos_m: [0.33, -0.9, 0.6], rpy_deg: [0, 0, 0]}
    tool: vg10
    camera: {pos_m: [0.09, 0.0, -0.07], look_at_m: [0.0, 0.0, 0.3], up_m: [1, 0, 0]}
    q_home: [-2.199, -1.487, 2.049, 1.008, 1.571, 2.513]
  - id: iiwa_gripper
    robot: iiwa
    base: {pos_m: [0.85, 0.15, 0.3], rpy_deg: [0, 0, 180]}
    tool: schunk_gripper
    camera: {pos_m: [0.06, 0.0, -0.09], look_at_m: [0.0, 0.0, 0.06], up_m: [1, 0, 0]}
    q_home: [2.6, 0.157, 0.0, -1.132, 0.0, 1.852, 0.0]   # parked turned away from the pack (towards +x, -y): at
    # joint 1 = 0 its upper arm hovered over the pack, where the wrench arm works, and over its way to the bins
    q_work: [0.0, 0.157, 0.0, -1.132, 0.0, 1.852, 0.0]   # its posture over the pack (null-space reference, hand-over)
bins:
  - {id: fasteners, category: recycle, pose: {pos_m: [1.15, 0.65, 0.0]}, size_m: [0.35, 0.35, 0.3]}
  - {id: waste, category: waste, pose: {pos_m: [-0.25, 1.05, 0.0]}, size_m: [0.35, 0.35, 0.3]}
  - {id: waste_front, category: waste, pose: {pos_m: [1.4, 0.35, 0.0]}, size_m: [0.3, 0.3, 0.3]}   # within the iiwa's reach
  - {id: reuse, category: reuse, pose: {pos_m: [-0.5, -1.3, 0.0]}, size_m: [0.35, 0.35, 0.3]}
  - {id: second_life, category: second_life, pose: {pos_m: [-0.6, -0.85, 0.0]}, size_m: [0.35, 0.35, 0.3]}
  - {id: recycle_modules, category: recycle, pose: {pos_m: [1.15, -1.05, 0.0]}, size_m: [0.4, 0.35, 0.3]}
  - {id: waste_covers, category: waste, pose: {pos_m: [1.15, -0.5, 0.0]}, size_m: [0.45, 0.45, 0.3]}
test_bed: {pose: {pos_m: [0.85, -1.55, 0.3]}, size_m: [0.36, 0.28, 0.02], height_m: 0.29}
fixtures:
  staging: {pose: {pos_m: [-0.05, -1.6, 0.3]}, size_m: [0.36, 0.28, 0.02], height_m: 0.29}
cameras:
  - {id: overview_front, pos_m: [2.4, 0.6, 1.8], look_at_m: [0.1, -0.2, 0.35]}
  - {id: overview_side, pos_m: [0.2, -2.8, 1.8], look_at_m: [0.0, -0.3, 0.35]}
