# Eye-in-hand Panda, 20 % wrong intrinsics, 0.5 px noise, HDVS with the manipulability null-space task.
name: panda_miscalibrated
camera: {px: 554.256, py: 554.256, u0: 320, v0: 240, width: 640, height: 480}
miscalibration: {fraction: 0.2}
target: {tag_size: 0.12}
robot:
  name: panda
  eMc: [0.05, -0.05, 0.04, 0, 0, -0.7853981633974483]
  dls: {mode: absolute_squared, damping: 0.1}
  null_space: {enabled: true, gain: 10.0, projector: exact}
initial: {cMo: [0.12, 0.08, 0.5, 0.35, -0.4, 0.6]}
desired: {cdMo: [0, 0, 0.4, 0, 0, 0]}
method: hdvs
noise: {pixel_std: 0.5}
max_iterations: 2000
