# The paper's Table (success %, stuck % / collision %, extra time s, average speed m/s), for
# the README's comparison and the table writer. Columns: agents per scenario as in `grid`.
# giant_eval --table runs every grid cell twice, the methods alone (comparable with the paper)
# and with our safety layer, on the TEST seeds (evaluation/splits.py).
grid:
  circle_eval: [10, 20, 40]
  doorway_eval: [5, 10, 15]
  corridor_eval: [8, 12, 16]
  random_eval: [10, 20, 40]
episodes: 30        # per cell of the grid, each block (giant_eval --table; --episodes overrides)
ablation:
  scenario: doorway_eval
  agents: 15
  episodes: 250     # as the paper's ablation (--ablation-episodes overrides)
  methods: [giant, giant-no-gp, giant-no-gnn]   # the methods alone (no safety layer)
  # The paper's ablation table (250 trials each), per method: success %, stuck %, collision %,
  # extra time s, average speed m/s.
  paper:
    giant: {success: 96.7, stuck: 3.3, collision: 0.0, extra_time: 18.7, speed: 0.42}
    giant-no-gp: {success: 92.7, stuck: 7.1, collision: 0.2, extra_time: 21.8, speed: 0.34}
    giant-no-gnn: {success: 93.2, stuck: 2.2, collision: 4.6, extra_time: 14.7, speed: 0.57}
paper:
  nh-orca:
    success: [100, 100, 72.5, 32, 31, 32.7, 95, 91.67, 80, 93, 95.5, 97.25]
    stuck: [0, 0, 10, 4, 19, 22, 0, 2.5, 6.25, 0, 0, 0]
    collision: [0, 0, 17.5, 64, 50, 45.33, 13.75, 14.17, 19.37, 7, 4.5, 2.75]
    extra_time: [6.9, 15.34, 56.16, 75, 77.39, 78.89, 23.24, 28.69, 43.06, 10.30, 11.10, 14.07]
    speed: [0.74, 0.57, 0.25, 0.09, 0.1, 0.1, 0.43, 0.28, 0.22, 0.7, 0.57, 0.44]
  drl-nav:
    success: [100, 100, 5, 100, 100, 91.3, 93.8, 90, 82.5, 99, 97, 95.3]
    stuck: [0, 0, 15, 0, 0, 6, 5, 8.33, 20, 1, 3, 4.2]
    collision: [0, 0, 80, 0, 0, 2.7, 0, 0, 0, 0, 0, 0.5]
    extra_time: [5.24, 8.45, 100.37, 2.21, 5.54, 16.51, 8.1, 14.8, 29.9, 2.34, 5.12, 9.09]
    speed: [0.82, 0.73, 0.06, 0.87, 0.76, 0.50, 0.71, 0.47, 0.32, 0.87, 0.69, 0.58]
  ga3c-cadrl:
    success: [100, 60, 52.5, 28, 20, 14.7, 73.75, 53.17, 20, 100, 95, 83.8]
    stuck: [0, 0, 0, 4, 2, 0.6, 0, 0, 0, 0, 0, 0.5]
    collision: [0, 40, 47.5, 68, 78, 84.6, 26.25, 45.83, 80, 0, 5, 15.7]
    extra_time: [5.23, 46.86, 56.76, 79.02, 87.80, 93.42, 31.42, 53.35, 88.74, 3.36, 9.16, 21.8]
    speed: [0.84, 0.56, 0.44, 0.11, 0.09, 0.07, 0.64, 0.18, 0.14, 0.81, 0.72, 0.31]
  giant:
    success: [100, 100, 95, 100, 99, 96.67, 100, 100, 97.5, 100, 99.5, 99.25]
    stuck: [0, 0, 0, 0, 1, 3.3, 0, 0, 2.5, 0, 0.5, 0.75]
    collision: [0, 0, 5, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    extra_time: [5.92, 8.69, 23.89, 4.38, 10.9, 18.71, 4.02, 14.18, 20.92, 1.54, 3.15, 6.59]
    speed: [0.79, 0.71, 0.48, 0.76, 0.55, 0.42, 0.78, 0.46, 0.36, 0.88, 0.77, 0.62]
