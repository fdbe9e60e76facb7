# Thesis set-up 3 (§5.4.3, Fig. 5.12): two Franka arms and a KUKA LBR with a motorised cutter and a Robotiq EPick
# suction gripper; RealSense cameras on the wrists (RL-based VS sorting, §5.4.3).
name: setup3
title: "Set-up 3: Panda + impact wrench, Panda + EPick, iiwa + cutter"
description: >-
  Module-level cell next to the pack: a Panda with the impact wrench works on the front-left stack, a Panda with
  the EPick sorts cells and light parts, the iiwa cuts module covers on the cutting fixture.
pack_pose: {pos_m: [0, 0, 0.2]}
platform_size_m: [1.7, 1.3, 0.2]
arms:
  - id: panda_wrench
    robot: panda
    base: {pos_m: [0.30, 0.72, 0.2], rpy_deg: [0, 0, -90]}
    tool: impact_wrench
    camera: {pos_m: [0.055, 0.0, -0.075], look_at_m: [0.0, 0.0, 0.04], up_m: [1, 0, 0]}
    q_home: [-0.715, -0.033, 0.307, -1.071, 0.011, 1.04, -1.974]
  - id: panda_suction
    robot: panda
    base: {pos_m: [0.30, -0.72, 0.2], rpy_deg: [0, 0, 90]}
    tool: epick
    camera: {pos_m: [0.07, 0.0, -0.07], look_at_m: [0.0, 0.0, 0.12], up_m: [1, 0, 0]}
    q_home: [0.003, -0.154, 0.331, -1.333, 0.054, 1.188, 1.921]
  - id: iiwa_cutter
    robot: iiwa
    base: {pos_m: [1.7, 0.55, 0.45], rpy_deg: [0, 0, 180]}   # on a 0.45 m pedestal behind the cutting fixture
    tool: cutter
    camera: {pos_m: [0.07, 0.0, -0.12], look_at_m: [0.0, 0.0, 0.25], up_m: [1, 0, 0]}
    q_home: [0.0, 0.57, 0.0, -1.368, 0.0, 1.204, 0.0]   # TCP 0.3 m over the fixture, pointing down
bins:
  - {id: fasteners, category: recycle, pose: {pos_m: [0.62, 1.05, 0.0]}, size_m: [0.3, 0.3, 0.3]}
  - {id: waste, category: waste, pose: {pos_m: [0.0, 1.05, 0.0]}, size_m: [0.3, 0.3, 0.3]}
  - {id: reuse, category: reuse, pose: {pos_m: [0.0, -1.1, 0.0]}, size_m: [0.3, 0.3, 0.3]}
  - {id: second_life, category: second_life, pose: {pos_m: [0.62, -1.1, 0.0]}, size_m: [0.3, 0.3, 0.3]}
  - {id: recycle_cells, category: recycle, pose: {pos_m: [1.25, -0.75, 0.0]}, size_m: [0.3, 0.3, 0.3]}
test_bed: {pose: {pos_m: [0.95, -0.75, 0.3]}, size_m: [0.34, 0.26, 0.02], height_m: 0.29}
fixtures:
  staging: {pose: {pos_m: [0.95, -0.35, 0.3]}, size_m: [0.34, 0.26, 0.02], height_m: 0.29}
  cutting: {pose: {pos_m: [1.05, 0.55, 0.35]}, size_m: [0.4, 0.32, 0.02], height_m: 0.34}
cameras:
  - {id: overview_front, pos_m: [2.3, 0.0, 1.7], look_at_m: [0.6, 0.2, 0.35]}
  - {id: overview_side, pos_m: [0.6, 2.4, 1.6], look_at_m: [0.6, 0.2, 0.35]}
