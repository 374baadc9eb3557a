# The 40 cm heap confirmation of docs/fidelity.md: the source study's heap (`paper`: 40 cm,
# 1.5 cm gap), R_d = 1.5, feed c_l = 0.1, R_rho = 1, 2 and 3 (the anchors of physics brief
# section 3), filled for 16 s, the buried deposit retired (docs/cost.md: every 1 s, 4 large
# diameters below the flowing layer, a held skin of 2). One series per factor level:
#
#   baseline      granmix's defaults
#   drop-0.15     feed.drop_height 0.15 m instead of 0.03 m above the expected surface
#   inlet-0       feed.inlet_speed 0 m/s: particles released at rest instead of at 0.5 m/s
#
# The chute screen's first factors join as further series once the screen has ranked them.
#
# The runs do not stop themselves (run.stop_when): a stop decides a class, and this grid
# measures the size of each factor's effect, which needs every run's full 16 s window.
#
#   granmix cases workflow/config/fidelity-heap.yaml --plan
#   snakemake --configfile workflow/config/fidelity-heap.yaml --cores 2
#   granmix sensitivity heap40 workflow/config/fidelity-heap.yaml -o docs/fidelity/heap40.csv
grid: fidelity-heap40
description: The fidelity study's 40 cm heaps at the source study's anchors, one series per factor level.
scene: paper
ranks: 1
mpi: mpiexec --bind-to none
coefficients: granmix-chute-v2
overrides:
  run: {duration: 16, retire: {interval: 1, depth: 4, skin: 2}}
  feed: {c_l: 0.1}
series:
  - name: baseline
    product:
      species.R_d: [1.5]
      species.R_rho: [1, 2, 3]
  - name: drop-0.15
    overrides: {feed: {drop_height: 0.15}}
    product:
      species.R_d: [1.5]
      species.R_rho: [1, 2, 3]
  - name: inlet-0
    overrides: {feed: {inlet_speed: 0.0}}
    product:
      species.R_d: [1.5]
      species.R_rho: [1, 2, 3]
