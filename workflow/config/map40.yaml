# The first 40 cm offset map (the heap-model study, docs/validation.md): the source study's
# grid rows R_d = 1.5 and R_d = 2 at feed c_l = 0.1 (workflow/config/paper.yaml), in its
# 40 cm heap, each case retiring its buried deposit (docs/cost.md) and stopping itself once
# its class is decided, at most 16 s (the fill of the fidelity grid's 40 cm anchors).
# The R_d = 1.5 row gains R_rho = 2.6: the 40 cm anchors put the DEM crossing at 2.53
# (2.46 to 2.58, docs/validation/crossings.csv), between the paper row's 2.36 and 3.
# Another point joins a row wherever two neighbours differ in sign and the crossing is not
# located to +-0.2 in R_rho.
#
#   granmix cases workflow/config/map40.yaml --plan
#   snakemake --configfile workflow/config/map40.yaml --cores 2
grid: map40
description: The 40 cm offset map's R_d = 1.5 and 2 rows at feed c_l = 0.1, retiring and self-stopping.
scene: paper
ranks: 1
mpi: mpiexec --bind-to none
coefficients: granmix-deposit-v2
overrides:
  run:
    duration: 16
    retire: {interval: 1, depth: 4, skin: 2}
    stop_when: {check_interval: 2, z: 2, se_floor: 0.01, confirm: 2}
series:
  - name: feed-0.1
    overrides: {feed: {c_l: 0.1}}
    points:
      # R_d = 1.5
      - {species.R_d: 1.5, species.R_rho: 1.2}
      - {species.R_d: 1.5, species.R_rho: 1.7}
      - {species.R_d: 1.5, species.R_rho: 2}
      - {species.R_d: 1.5, species.R_rho: 2.36}
      - {species.R_d: 1.5, species.R_rho: 2.6}
      - {species.R_d: 1.5, species.R_rho: 3}
      # R_d = 2
      - {species.R_d: 2, species.R_rho: 1.69}
      - {species.R_d: 2, species.R_rho: 2.4}
      - {species.R_d: 2, species.R_rho: 2.82}
      - {species.R_d: 2, species.R_rho: 3.33}
      - {species.R_d: 2, species.R_rho: 4.24}
