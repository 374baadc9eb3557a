$schema: "https://json-schema.org/draft/2020-12/schema"
$id: "granmix/calibration.schema.yaml"
title: granmix calibration of C_1 and C_2
description: >
  A calibration grid of periodic-chute runs (workflow/schemas/chute.schema.yaml), the
  measurement of w_l / (gamma_dot d_s) against the local c_l in each, the per-point fit of
  (1 - c_l)(C_1 + C_2 c_l) and the smooth surfaces over (R_d, R_rho). Read by
  `granmix calibrate` and by the workflow's calibrate target.
type: object
additionalProperties: false
required: [name, fit]
properties:
  name:
    type: string
    description: Name of the coefficient set written (also its file name, <name>.yaml).
    pattern: "^[A-Za-z0-9_.-]+$"
  scene:
    type: object
    description: Chute-scene fields applied to every case (any field of chute.schema.yaml except species.R_d, species.R_rho, mixture.c_l and run.seed, which the grid sets).
    default: {}
  fit:
    type: object
    additionalProperties: false
    description: The rectangular grid of (R_d, R_rho) points whose C_1, C_2 make the surfaces.
    required: [R_d, R_rho]
    properties:
      R_d:
        type: array
        description: Size ratios (1 to 3), increasing.
        items: {type: number, minimum: 1, maximum: 3}
        minItems: 1
      R_rho:
        type: array
        description: Density ratios (0.1 to 10), increasing.
        items: {type: number, minimum: 0.1, maximum: 10}
        minItems: 1
      exclude:
        type: array
        description: >
          Grid points left out of the rectangle (R_d, R_rho), e.g. those whose chute the
          scene validation refuses; the coefficient set's validity then also caps the mass
          ratio R_rho R_d^3 at the largest fitted one.
        items:
          type: array
          items: {type: number}
          minItems: 2
          maxItems: 2
        default: []
  c_l:
    type: array
    description: Initial large-particle volume fractions of the runs at every point; together they cover the local concentrations the fit sees.
    items: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
    minItems: 1
    default: [0.25, 0.5, 0.75]
  seeds:
    type: array
    description: Seeds of the initial packing, one run per seed at every point and c_l of the fit grid.
    items: {type: integer, minimum: 0}
    minItems: 1
    default: [1]
  held_out:
    type: array
    description: (R_d, R_rho) points run like the grid but not used in the fit; the surfaces must predict them.
    items:
      type: array
      items: {type: number, exclusiveMinimum: 0}
      minItems: 2
      maxItems: 2
    default: []
  seed_repeat:
    type: object
    additionalProperties: false
    description: Points of the fit grid run again with other seeds, fitted on their own, to show the uncertainties are honest.
    default: {}
    properties:
      points:
        type: array
        description: (R_d, R_rho) points, each on the fit grid.
        items:
          type: array
          items: {type: number, exclusiveMinimum: 0}
          minItems: 2
          maxItems: 2
        default: []
      seeds:
        type: array
        description: The other seeds.
        items: {type: integer, minimum: 0}
        default: [2]
  analysis:
    type: object
    additionalProperties: false
    description: How w_l, gamma_dot and c_l are measured in each run (granmix.measure.layer.measure_run) and which bins are fitted (granmix.measure.layer.select_bins).
    default: {}
    properties:
      t_start:
        type: number
        description: Simulated time before which frames are not used (settling and start of the flow), s.
        minimum: 0
        default: 0.5
      window:
        type: number
        description: Length of the time windows each giving one measurement per bin, s; the concentration profile evolves between windows.
        exclusiveMinimum: 0
        default: 0.5
      block:
        type: number
        description: >
          Length of the time blocks whose means give the standard errors, s; longer than the
          velocity correlation time (in the default chute the errors from 0.05 s and 0.1 s
          blocks agree within 5 %).
        exclusiveMinimum: 0
        default: 0.05
      bin_width:
        type: number
        description: Thickness of the bins normal to the base, in large diameters d_l.
        exclusiveMinimum: 0
        default: 1.0
      min_solid_fraction:
        type: number
        description: Bins whose mean solid fraction is below this (the dilute surface) are not used.
        minimum: 0
        maximum: 0.7
        default: 0.45
      min_shear_rate:
        type: number
        description: Bins whose shear rate is below this fraction of the largest shear rate among the run's dense bins (the creeping bed) are not used.
        minimum: 0
        maximum: 1
        default: 0.1
      diffusion_correction:
        type: boolean
        description: >
          Add the Fickian part D (dc_l/dz) / c_l, D = A gamma_dot dbar^2 with A = 0.042
          (physics brief section 3), back to the measured relative velocity before the fit,
          so that w_l is the segregation velocity of the advection-diffusion model that
          granmix.model.continuum solves with the same D. The report gives the fit without it too.
        default: true
      flux_weights:
        type: boolean
        description: >
          Weight each bin by its share of the along-surface flux (solid fraction times
          speed, over the run's mean) as well as by its error, so the fit follows the bins
          that carry what the deposit is laid from (granmix.measure.layer.select_bins).
          Heap layer tables only: a chute table has no along-surface speed and is refused.
        default: false
  surface:
    type: object
    additionalProperties: false
    description: The smooth surfaces over (R_d, R_rho).
    default: {}
    properties:
      degree_R_d:
        type: integer
        description: Highest power of ln R_d in the polynomial surfaces (at most one fewer than the R_d values of the grid).
        minimum: 0
        maximum: 3
        default: 1
      degree_R_rho:
        type: integer
        description: Highest power of ln R_rho in the polynomial surfaces (at most one fewer than the R_rho values of the grid).
        minimum: 0
        maximum: 3
        default: 1
  ranks:
    type: integer
    description: MPI ranks per LIGGGHTS run.
    minimum: 1
    default: 1
  mpi:
    type: string
    description: >-
      MPI launcher of the workflow's chute runs (may carry options). Open MPI's mpiexec
      binds the single rank of every launch to the first core, so two 1-rank runs side
      by side would share one core; --bind-to none leaves the placement to the kernel.
      The SLURM profile replaces it with srun.
    minLength: 1
    default: mpiexec --bind-to none
