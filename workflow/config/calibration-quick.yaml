# The reduced calibration shipped as granmix-chute-v1: a 3 x 4 fit grid, three held-out
# points and a seed repeat of two grid points, on the default chute
# (workflow/schemas/chute.schema.yaml: 16 d_l long, 4 d_l gap, 8 d_l deep, 34 degrees,
# 2.5 s of flow). 51 runs.
name: granmix-chute-v1
fit:
  R_d: [1.25, 1.5, 2.0]
  R_rho: [1.0, 2.0, 3.0, 4.0]
c_l: [0.25, 0.5, 0.75]
seeds: [1]
held_out:
  - [1.5, 1.5]
  - [1.75, 2.0]
  - [2.0, 2.5]
seed_repeat:
  points:
    - [1.5, 1.0]
    - [2.0, 3.0]
  seeds: [2]
# Quadratic in ln R_d, linear in ln R_rho: with 3 x 4 points the bilinear surface leaves
# chi^2 = 17.8 (C_1) and 15.8 (C_2) on 8 degrees of freedom; this one 4.1 and 6.0 on 6.
surface:
  degree_R_d: 2
  degree_R_rho: 1
