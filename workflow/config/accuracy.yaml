# The cost-accuracy study as run on a shared 2-core machine (docs/accuracy.md):
#
#   snakemake accuracy --configfile workflow/config/accuracy.yaml --cores 2
#
# Four representative points (physics brief §3: at R_d = 1.5 and c_l = 0.1 large
# particles rise at R_rho = 1, stay nearly mixed at R_rho = 2 and sink at R_rho = 3; one
# point at c_l = 0.6) in the demo heap, filled for 4 s instead of the demo's 2.5 s so
# that the duration axis reaches past the demo's duration. Every point on the time-step
# axis (the time steps other than N = 20 stop at 3 s) and on the heap-size axis in the
# demo heap and twice its width; the source study's 40 cm heap for the c_l = 0.6 point
# only, filled for 16 s on both cores. workflow/config/accuracy-cluster.yaml is the full
# study.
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
  points: [rising, mixed, sinking, feed-0.6]
  # N = 10 is below the scene validation limit (granmix.scenes.limits.MIN_STEPS_PER_COLLISION);
  # the study builds it on its study-only path to measure what the limit protects.
  steps_per_collision: [10, 20, 40, 80]
  # Compared on the deposit up to 3 s: the N = 10, 40 and 80 runs keep the 4 s scene
  # (box and feed) but stop at 3 s.
  end_time: 3.0
scale:
  points: [rising, mixed, sinking, feed-0.6]
  heaps:
    - {name: demo}
    # Twice the demo's width, filled for the same 4 s (about the same particles and so
    # the same cost; its surface rises at q / W, half as fast, so its deposit is half
    # as thick).
    - {name: demo-x2, overrides: {geometry: {width: 0.2}}}
    # The source study's 40 cm heap with its 1.5 cm gap (physics brief §4), for the
    # c_l = 0.6 point only (the one the demo resolves) and on both cores: filled for
    # 16 s, about 40,000 particles at the end.
    - name: paper
      points: [feed-0.6]
      ranks: 2
      overrides:
        geometry: {width: 0.4, gap: 0.015, bottom_angle: 28}
        run: {duration: 16, restart_interval: 2}
