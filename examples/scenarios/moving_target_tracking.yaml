# Thesis case 3: a tag held by a second Panda that moves; the camera Panda tracks it.
name: moving_target
camera: {px: 554.256, py: 554.256, u0: 320, v0: 240}
target:
  tag_size: 0.12
  motion: {type: second_arm, robot: panda, amplitude: [0.35, 0.25, 0.3, 0.3, 0.35, 0.3, 0.5], frequency: 0.04}
robot: panda
initial: {cMo: [0, 0, 0.4, 0, 0, 0]}
desired: {cdMo: [0, 0, 0.4, 0, 0, 0]}
method: hdvs
max_iterations: 1000
