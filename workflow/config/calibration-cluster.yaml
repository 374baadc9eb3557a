# A larger calibration for a cluster: a finer grid reaching lighter large particles,
# five initial concentrations, two seeds at every point, a longer and wider chute with
# longer runs (smaller errors per point), more held-out points and a seed repeat.
# 6 x 7 points less the 4 of the heavy corner, x 5 c_l x 2 seeds, + held-out and repeat
# runs = 420 runs; run the shards as array jobs (`granmix calibrate run ... --shard K/N`,
# one rank each) or in the workflow's calibrate target with the SLURM profile.
name: granmix-chute-cluster
scene:
  geometry:
    length: 24
    gap: 5
    depth: 10
  run:
    duration: 5
fit:
  R_d: [1.25, 1.5, 1.75, 2.0, 2.5, 3.0]
  R_rho: [0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0]
  # The heavy corner the chute refuses (granmix.scenes.chute.MAX_SETTLING_IMPACT_SCALE; the
  # deeper bed here falls further as it settles): run it with t_c halved in a separate
  # calibration if it is needed.
  exclude:
    - [2.5, 5.0]
    - [3.0, 3.0]
    - [3.0, 4.0]
    - [3.0, 5.0]
c_l: [0.1, 0.3, 0.5, 0.7, 0.9]
seeds: [1, 2]
held_out:
  - [1.35, 1.25]
  - [1.6, 2.5]
  - [2.25, 1.75]
  - [2.75, 2.5]
  - [2.25, 5.0]
seed_repeat:
  points:
    - [1.5, 1.0]
    - [2.0, 3.0]
    - [3.0, 2.0]
  seeds: [3]
analysis:
  t_start: 0.5
  window: 0.5
surface:
  degree_R_d: 3
  degree_R_rho: 3
