# The cost-accuracy study as run on a shared 2-core machine (docs/accuracy.md):
#
#   snakemake accuracy --configfile workflow/config/accuracy.yaml --cores 2
#
# Four representative points (physics brief §3: at R_d = 1.5 and c_l = 0.1 large
# particles rise at R_rho = 1, stay nearly mixed at R_rho = 2 and sink at R_rho = 3; one
# point at c_l = 0.6) in the demo heap, filled for 4 s instead of the demo's 2.5 s so
# that the duration axis reaches past the demo's duration. Reduced to fit two cores:
# the time-step axis and the heap-size axis are run for the near-mixed point only, the
# time steps other than N = 20 stop at 3 s, and the largest heap is the double-width
# demo; workflow/config/accuracy-cluster.yaml is the full study.
study: accuracy
description: Error against run time at four points in the demo heap, on one core per run.
scene: demo
ranks: 1
# Open MPI binds a single rank to core 0 by default, which stacks every run of the
# study on one core; --bind-to none lets the scheduler spread them.
mpi: mpiexec --bind-to none
band: 0.015
sigmas: 2
overrides:
  run: {duration: 4, steps_per_collision: 20}
points:
  rising:   {species.R_d: 1.5, species.R_rho: 1, feed.c_l: 0.1}
  mixed:    {species.R_d: 1.5, species.R_rho: 2, feed.c_l: 0.1}
  sinking:  {species.R_d: 1.5, species.R_rho: 3, feed.c_l: 0.1}
  feed-0.6: {species.R_d: 1.5, species.R_rho: 2, feed.c_l: 0.6}
duration:
  points: [rising, mixed, sinking, feed-0.6]
  end_times: [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]
timestep:
  points: [mixed]
  # N = 10 is below the scene validation limit (granmix.config.MIN_STEPS_PER_COLLISION);
  # the study builds it on its study-only path to measure what the limit protects.
  steps_per_collision: [10, 20, 40, 80]
  # Compared on the deposit up to 3 s: the N = 10, 40 and 80 runs keep the 4 s scene
  # (box and feed) but stop at 3 s, which is what the session had room for.
  end_time: 3.0
scale:
  points: [mixed]
  heaps:
    - {name: demo}
    # Twice the demo's width, filled for the same 4 s (about the same particles and so
    # the same cost; its surface rises at q / W, half as fast, so its deposit is half
    # as thick). A longer fill did not fit the session.
    - {name: demo-x2, overrides: {geometry: {width: 0.2}}}
