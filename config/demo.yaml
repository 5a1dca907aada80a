# make demo: headless circle scenario with the built-in goal-seeking controller.
scenario: circle_eval
agents: 10
seed: 0
noise: true
max_time_s: 60.0
output_dir: results/demo
