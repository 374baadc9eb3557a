# The full calibration grid: R_d {1.25, 1.5, 2, 2.5, 3} x R_rho {1, 1.5, 2, 3, 4}, three
# initial concentrations per point, three held-out points and a seed repeat of two grid
# points, on the default chute (workflow/schemas/chute.schema.yaml: 16 d_l long, 4 d_l
# gap, 8 d_l deep, 34 degrees, 2.5 s of flow). 90 runs; `granmix calibrate plan` prints
# the particle-steps and the time they take at a given throughput.
#
#   granmix calibrate run workflow/config/calibration.yaml -w results/calibration --shard 0/2 &
#   granmix calibrate run workflow/config/calibration.yaml -w results/calibration --shard 1/2
#   granmix calibrate measure workflow/config/calibration.yaml -w results/calibration -o bins.csv --costs costs.csv
#   granmix calibrate fit workflow/config/calibration.yaml bins.csv -o granmix-chute-v2.yaml --costs costs.csv
name: granmix-chute-v2
fit:
  R_d: [1.25, 1.5, 2.0, 2.5, 3.0]
  R_rho: [1.0, 1.5, 2.0, 3.0, 4.0]
  # The corner the chute refuses (granmix.scenes.chute.MAX_SETTLING_IMPACT_SCALE): at R_d = 3,
  # R_rho = 3 the loose start lost a particle while it settled; R_rho = 4 lands harder.
  exclude:
    - [3.0, 3.0]
    - [3.0, 4.0]
c_l: [0.25, 0.5, 0.75]
seeds: [1]
held_out:
  - [1.75, 1.25]
  - [1.75, 2.5]
  - [2.75, 3.5]
seed_repeat:
  points:
    - [1.5, 1.0]
    - [2.0, 3.0]
  seeds: [2]
surface:
  degree_R_d: 2
  degree_R_rho: 2
