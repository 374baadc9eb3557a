# The demo grid (the default config): eight `demo` heaps (10 cm wide, 1 cm gap, about
# a minute each on one core) at feed c_l = 0.1, run two at a time on a 2-core machine.
#
# The points straddle the source study's anchors (physics brief §3): at R_d = 1.5 and
# c_l = 0.1 large particles rise at R_rho = 1, stay nearly mixed at R_rho = 2 and sink at
# R_rho = 3; R_d = 2 needs a larger density ratio to balance its stronger percolation.
# The demo heap is a quarter of the source study's length, so it segregates less, but
# the sign of the offset, and so where the mixed band lies, should not move (brief §6).
# Measured (docs/accuracy.md): the demo's offsets are 0.4 to 0.7 of the larger heaps'
# and keep their class at all four points tested; with 2.5 s of filling (N = 20) the
# uncertainty at c_l = 0.1 is 0.01 to 0.03, so the demo tells strong rising or sinking
# apart but cannot place a point inside the ±0.015 band; that needs the paper grid.
grid: demo
description: Demo grid, 2 size ratios x 4 density ratios at feed c_l = 0.1 in the 10 cm demo heap.
scene: demo
# One rank per run: two runs side by side use the two cores better than one run on two
# ranks (parallel efficiency about 0.86 at two ranks).
ranks: 1
# Open MPI's mpiexec binds the ranks of every launch to the first cores, so runs side by
# side would share a core; --bind-to none leaves the placement to the kernel.
mpi: mpiexec --bind-to none
# The model curves come from the default coefficient set, granmix-deposit-v2, inferred
# from granmix's own heap deposits (docs/calibration.md): R_d 1.25 to 2.5, R_rho 1 to 4.24,
# feeds c_l 0.1 to 0.6, which holds every point of this grid.
coefficients: granmix-deposit-v2
series:
  - name: feed-0.1
    overrides: {feed: {c_l: 0.1}}
    product:
      species.R_d: [1.5, 2]
      species.R_rho: [1, 2, 3, 4]
    snapshots:
      - {species.R_d: 1.5, species.R_rho: 1}
      - {species.R_d: 1.5, species.R_rho: 3}
