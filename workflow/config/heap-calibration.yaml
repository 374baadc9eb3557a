# The heap calibration of the heap-model study (docs/validation.md): the segregation model's
# inputs measured where the model is used, in the steady flowing layer of bounded heaps
# (physics brief section 7), by `granmix calibrate measure-heap`. 4 size ratios x 4 density
# ratios, each fed at c_l = 0.1 and at c_l = 0.5 (together they cover the local
# concentrations), in the source study's heap at half its width (20 cm, same gap, bottom
# angle and feed rate), filled for 10 s, retiring its buried deposit. Half the width is a
# choice to be checked before the grid runs: the 20 cm heap's local values must agree with
# the 40 cm heap's within their errors at the same point: series `check-40cm` (R_rho = 1 at
# full width, run for the check) and `check-40cm-map` (R_rho = 2 and 3, the 40 cm map's own
# runs, workflow/config/map40.yaml, whose ids they share).
#
#   granmix cases workflow/config/heap-calibration.yaml --plan     # 9.2 core-h of its own, 1.7 shared with the map
#   for s in feed-0.1 feed-0.5 check-40cm; do granmix cases workflow/config/heap-calibration.yaml --ids --series $s; done \
#       | sed 's#.*#results/heap-calibration/cases/&/metrics.json#' \
#       | xargs snakemake --configfile workflow/config/heap-calibration.yaml --cores 2
#   granmix calibrate measure-heap results/heap-calibration/cases/* results/map40/cases/{9086e85166,0b04ac8499} \
#       --previous docs/validation/heap-bins.csv -o docs/validation/heap-bins.csv \
#       --costs docs/validation/heap-costs.csv --previous-costs docs/validation/heap-costs.csv
#       # each session adds its finished runs (no --previous the first time)
grid: heap-calibration
description: Heap calibration of C_1 and C_2, 4 x 4 (R_d, R_rho) at feed c_l 0.1 and 0.5, 20 cm heaps, 10 s.
scene: paper
ranks: 1
mpi: mpiexec --bind-to none
coefficients: granmix-deposit-v2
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
  # The 40 cm map's own runs at two of the fitted points: the overrides are map40.yaml's,
  # so the cases have its ids and one run serves both studies (measure-heap takes them
  # from results/map40/cases/). The R_rho = 3 run stops itself once its class is decided,
  # so its layer is measured over fewer steady seconds than the others'.
  - name: check-40cm-map
    overrides:
      feed: {c_l: 0.1}
      geometry: {width: 0.4}
      run:
        duration: 16
        stop_when: {check_interval: 2, z: 2, se_floor: 0.01, confirm: 2}
    points:
      - {species.R_d: 1.5, species.R_rho: 2}
      - {species.R_d: 1.5, species.R_rho: 3}
