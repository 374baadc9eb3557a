# The heap calibration of the heap-model study (docs/validation.md): the segregation model's
# inputs measured where the model is used, in the steady flowing layer of bounded heaps
# (physics brief section 7), by `granmix calibrate measure-heap`. 4 size ratios x 4 density
# ratios, each fed at c_l = 0.1 and at c_l = 0.5 (together they cover the local
# concentrations), in the source study's heap at half its width (20 cm, same gap, bottom
# angle and feed rate), filled for 10 s, retiring its buried deposit. Half the width is a
# choice to be checked before the grid runs: the 20 cm heap's local values must agree with
# the 40 cm heap's within their errors at the same point (series `check-40cm`, the two
# anchors of docs/cost.md at full width).
#
#   granmix cases workflow/config/heap-calibration.yaml --plan     # 10 core-h with the 40 cm check
#   snakemake --configfile workflow/config/heap-calibration.yaml --cores 2
#   granmix calibrate measure-heap results/heap-calibration/cases/* --previous docs/validation/heap-bins.csv \
#       -o docs/validation/heap-bins.csv    # each session adds its finished runs (no --previous the first time)
grid: heap-calibration
description: Heap calibration of C_1 and C_2, 4 x 4 (R_d, R_rho) at feed c_l 0.1 and 0.5, 20 cm heaps, 10 s.
scene: paper
ranks: 1
mpi: mpiexec --bind-to none
coefficients: granmix-chute-v2
overrides:
  run: {duration: 10, retire: {interval: 1, depth: 4, skin: 2}}
  geometry: {width: 0.2}
series:
  - name: feed-0.1
    overrides: {feed: {c_l: 0.1}}
    product:
      species.R_d: [1.25, 1.5, 2, 2.5]
      species.R_rho: [1, 2, 3, 4]
  - name: feed-0.5
    overrides: {feed: {c_l: 0.5}}
    product:
      species.R_d: [1.25, 1.5, 2, 2.5]
      species.R_rho: [1, 2, 3, 4]
  - name: check-40cm
    overrides: {feed: {c_l: 0.1}, geometry: {width: 0.4}, run: {duration: 16}}
    points:
      - {species.R_d: 1.5, species.R_rho: 1}
      - {species.R_d: 1.5, species.R_rho: 3}
