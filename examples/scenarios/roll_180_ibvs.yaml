# The Chaumette conundrum: a pure 180° roll about the optical axis. IBVS with the current interaction matrix
# translates backward forever (try --method hdvs, pbvs or partitioned, or symmetric_goal_guard: true).
name: roll_180
preset: visp_parity
target: {points: [[-0.1, -0.1, 0], [0.1, -0.1, 0], [0.1, 0.1, 0], [-0.1, 0.1, 0]]}
initial: {cMo: [0, 0, 1.0, 0, 0, 3.141592653589793]}
desired: {cdMo: [0, 0, 1.0, 0, 0, 0]}
method: ibvs
interaction: current
max_iterations: 600
