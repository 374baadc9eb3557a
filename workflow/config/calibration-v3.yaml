# granmix-chute-v3: the full calibration grid of granmix-chute-v2 (workflow/config/calibration.yaml:
# R_d {1.25, 1.5, 2, 2.5, 3} x R_rho {1, 1.5, 2, 3, 4}, three held-out points, a seed repeat of
# two grid points, the default chute) with a fourth initial concentration, c_l = 0.1. The
# v2 runs start at 0.25, 0.5 and 0.75, so the low-c_l end that decides the c_l = 0.1 band
# (the source study's anchors, the 40 cm map) is sampled least, and the set's y there is
# an extrapolation of the quadratic form (docs/calibration.md, "granmix-chute-v3").
# The 84 cases of v2 keep their ids; only the 28 at c_l = 0.1 run:
#
#   granmix calibrate plan workflow/config/calibration-v3.yaml --list     # the c_l=0.1 lines are the new cases
#   granmix calibrate run workflow/config/calibration-v3.yaml -w results/calibration-v3 --case ID ...
#   granmix calibrate measure workflow/config/calibration-v3.yaml -w results/calibration-v3 \
#       --previous granmix/data/coefficients/granmix-chute-v2.bins.csv \
#       --previous-costs granmix/data/coefficients/granmix-chute-v2.costs.csv -o bins.csv --costs costs.csv
#   granmix calibrate fit workflow/config/calibration-v3.yaml bins.csv -o granmix-chute-v3.yaml --costs costs.csv
name: granmix-chute-v3
fit:
  R_d: [1.25, 1.5, 2.0, 2.5, 3.0]
  R_rho: [1.0, 1.5, 2.0, 3.0, 4.0]
  exclude:
    # The corner the chute refuses (granmix.scenes.chute.MAX_SETTLING_IMPACT_SCALE): at R_d = 3,
    # R_rho = 3 the loose start lost a particle while it settled; R_rho = 4 lands harder.
    - [3.0, 3.0]
    - [3.0, 4.0]
c_l: [0.1, 0.25, 0.5, 0.75]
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
