# The test grid: three `tiny` heaps on two MPI ranks each, a couple of seconds per run.
# Used by tests/workflow/test_workflow.py and by the SLURM test (tests/workflow/test_slurm.py), which runs
# it under both profiles and compares results/test/summary.csv.
grid: test
description: Three tiny heaps at feed c_l = 0.1 at R_d 1.5 (R_rho 1 and 3) and R_d 1.25 (R_rho 2), for tests.
scene: tiny
ranks: 2
# Open MPI's mpiexec binds the ranks of every launch to the first cores, so runs side by
# side would share a core; --bind-to none leaves the placement to the kernel.
mpi: mpiexec --bind-to none
coefficients: null
series:
  - name: feed-0.1
    overrides: {feed: {c_l: 0.1}}
    points:
      - {species.R_d: 1.5, species.R_rho: 1}
      - {species.R_d: 1.5, species.R_rho: 3}
      - {species.R_d: 1.25, species.R_rho: 2}
    snapshots:
      - {species.R_d: 1.5, species.R_rho: 3}
