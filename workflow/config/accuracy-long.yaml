# Longer demo-heap runs to measure, not extrapolate, the duration that resolves the
# ±0.015 band at feed c_l = 0.1 (docs/accuracy.md):
#
#   snakemake accuracy --configfile workflow/config/accuracy-long.yaml --cores 2
#
# The 4 s study (workflow/config/accuracy.yaml) extrapolated about 10 s for the rising
# point and 6 s for the sinking one (se falling as 1/sqrt(T - t_s)). Here both are filled
# for 9 s and analysed at increasing end times; the near-mixed point, extrapolated to
# 14.5 s, is left to the cluster study. One run per point, one core each (2 x 9 s is
# about 2,100 CPU seconds).
study: accuracy-long
description: Demo heap filled for 9 s at the rising and sinking points, analysed at increasing durations.
scene: demo
ranks: 1
mpi: mpiexec --bind-to none
band: 0.015
sigmas: 2
overrides:
  run: {duration: 9, steps_per_collision: 20}
points:
  rising:  {species.R_d: 1.5, species.R_rho: 1, feed.c_l: 0.1}
  sinking: {species.R_d: 1.5, species.R_rho: 3, feed.c_l: 0.1}
duration:
  points: [rising, sinking]
  end_times: [2.5, 3, 4, 5, 6, 7, 8, 9]
timestep:
  points: [rising, sinking]
  steps_per_collision: [20]
scale:
  points: [rising, sinking]
  heaps:
    - {name: demo}
