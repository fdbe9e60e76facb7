# The author's published code: component-selection HDVS, gains (1.5, 0.4, 30) on ‖L⁺e‖∞, continuous start,
# no DLS damping, no null-space task, π guard on (the presets on the documentation's deviations page).
name: as_coded
preset: as_coded
camera: {px: 557.89661, py: 550.29545, u0: 318.59805, v0: 243.64224}
believed_camera: {px: 550.89661, py: 540.29545, u0: 300.59805, v0: 220.64224}
target: {tag_size: 0.12}
robot: panda
initial: {cMo: [0.0, 0.0, 0.4, 0.0, 0.0, 1.5707963267948966]}
desired: {cdMo: [0, 0, 0.4, 0, 0, 0]}
method: hdvs
stop: {error_sq_below: 9.0e-5}
