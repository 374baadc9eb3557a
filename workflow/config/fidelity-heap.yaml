# The 40 cm heap confirmation of docs/fidelity.md: the source study's heap (`paper`: 40 cm,
# 1.5 cm gap), R_d = 1.5, feed c_l = 0.1, R_rho = 1, 2 and 3 (the anchors of physics brief
# section 3), filled for 16 s, the buried deposit retired (docs/cost.md: every 1 s, 4 large
# diameters below the flowing layer, a held skin of 2). One series per factor level:
#
#   baseline      granmix's defaults
#   drop-0.15     feed.drop_height 0.15 m instead of 0.03 m above the expected surface
#   rolling-0.02  contacts.rolling_friction 0.02 instead of 0: the screen's first-ranked factor
#                 (main effect +0.006 +- 0.005 at R_rho 2, +0.008 +- 0.004 at R_rho 3)
#   wall-0.25     contacts.friction_wall 0.25 instead of 0.5: the one screened factor that
#                 leans to sinking at both points (-0.005 +- 0.005, -0.006 +- 0.004)
#   no-tangential-damping, kt-1
#                 contacts.tangential_damping 0 instead of 1, contacts.kt_over_kn 1 instead of
#                 2/7: the two unstated choices that lower the heap's angle, by 1.3 degrees each
#                 in the 10 cm angle screen (workflow/config/angle-screen.yaml)
#
# The inlet speed has no series: at rest and at 0.1 m/s the feed region could not place the
# study's feed rate, and the scene check now refuses inlet speeds below about 0.16 m/s
# (docs/fidelity.md, "The inlet speed"); over the speeds it admits the impact speed only
# moves between 0.78 and 0.92 m/s, and drop-0.15 varies it more (to 1.79 m/s).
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
coefficients: granmix-deposit-v2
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
  - name: rolling-0.02
    overrides: {contacts: {rolling_friction: 0.02}}
    product:
      species.R_d: [1.5]
      species.R_rho: [1, 2, 3]
  - name: wall-0.25
    overrides: {contacts: {friction_wall: 0.25}}
    product:
      species.R_d: [1.5]
      species.R_rho: [1, 2, 3]
  - name: no-tangential-damping
    overrides: {contacts: {tangential_damping: 0.0}}
    product:
      species.R_d: [1.5]
      species.R_rho: [1, 2, 3]
  - name: kt-1
    overrides: {contacts: {kt_over_kn: 1.0}}
    product:
      species.R_d: [1.5]
      species.R_rho: [1, 2, 3]
