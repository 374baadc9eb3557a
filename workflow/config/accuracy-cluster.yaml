# The full cost-accuracy study, for a cluster (docs/accuracy.md):
#
#   snakemake accuracy --configfile workflow/config/accuracy-cluster.yaml --profile workflow/profiles/slurm
#
# Every representative point on every axis: durations up to 8 s in the demo heap, the
# time step N = t_c / dt from 10 (below the scene validation limit, built on the study's
# study-only path) to 80, and three heaps: the demo (10 cm), twice its width, and the
# source study's 40 cm heap with its 1.5 cm gap (physics brief §4). Each heap is filled
# until its surface has risen about as far as the demo's does in 8 s (the surface rises
# at q / W). The 40 cm heap holds on the order of 1e5 particles after 32 s: hours per
# run on one core, so it runs on 4 ranks.
study: accuracy-cluster
description: Full cost-accuracy study, all points on all axes, up to the source study's 40 cm heap.
scene: demo
ranks: 4
mpi: mpiexec
band: 0.015
sigmas: 2
overrides:
  run: {duration: 8, steps_per_collision: 20}
points:
  rising:   {species.R_d: 1.5, species.R_rho: 1, feed.c_l: 0.1}
  mixed:    {species.R_d: 1.5, species.R_rho: 2, feed.c_l: 0.1}
  sinking:  {species.R_d: 1.5, species.R_rho: 3, feed.c_l: 0.1}
  feed-0.6: {species.R_d: 1.5, species.R_rho: 2, feed.c_l: 0.6}
duration:
  points: [rising, mixed, sinking, feed-0.6]
  end_times: [1, 1.5, 2, 2.5, 3, 4, 5, 6, 7, 8]
timestep:
  points: [rising, mixed, sinking, feed-0.6]
  steps_per_collision: [10, 20, 40, 80]
scale:
  points: [rising, mixed, sinking, feed-0.6]
  heaps:
    - {name: demo}
    - {name: demo-x2, overrides: {geometry: {width: 0.2}, run: {duration: 16}}}
    - name: paper
      overrides:
        geometry: {width: 0.4, gap: 0.015, bottom_angle: 28}
        run: {duration: 32, dump_interval: 0.5, restart_interval: 2, thermo_interval: 0.1}
