$schema: "https://json-schema.org/draft/2020-12/schema"
$id: "granmix/sensitivity.schema.yaml"
title: granmix sensitivity screen of the modelling choices the source study leaves unstated
description: >
  A two-level fractional factorial screen in the periodic chute (workflow/schemas/chute.schema.yaml):
  each factor is one scene field at two levels, each design row one chute run per point
  and repeat, the response w_l / (gamma_dot d_s) in the sheared bins; the report gives
  each factor's main effect with its error (docs/fidelity.md). Read by
  `granmix sensitivity` and by the workflow's sensitivity target.
type: object
additionalProperties: false
required: [screen]
properties:
  screen:
    type: object
    additionalProperties: false
    description: The screen.
    required: [name, points, factors]
    properties:
      name:
        type: string
        description: Name of the screen (its results directory, results/sensitivity/<name>).
        pattern: "^[A-Za-z0-9_.-]+$"
      scene:
        type: object
        description: Chute fields every run shares (nested as in the chute schema); the points and factors set the rest.
        default: {}
      c_l:
        type: number
        description: Initial volume fraction of large particles in every run's bed.
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.1
      points:
        type: array
        description: The (R_d, R_rho) points the screen runs at, each [R_d, R_rho].
        minItems: 1
        items:
          type: array
          items: {type: number, exclusiveMinimum: 0}
          minItems: 2
          maxItems: 2
      repeats:
        type: integer
        description: >
          Runs per design row and point with different seeds (1, 2, ...); with 2 or more
          the effects' errors come from the repeats' scatter, with 1 from the runs'
          own measurement errors only.
        minimum: 1
        maximum: 10
        default: 2
      runs:
        type: integer
        enum: [4, 8, 16, 32]
        description: >
          Rows of the two-level design (a Hadamard matrix): at most runs - 1 factors.
          Main effects are free of one another but aliased with two-factor interactions
          (resolution III) unless the factors are few.
        default: 16
      factors:
        type: object
        description: >
          Factor name -> {field, low, high}: a dotted chute field and its two levels. The low
          level is granmix's default where it has one.
        minProperties: 1
        additionalProperties:
          type: object
          additionalProperties: false
          required: [field, low, high]
          properties:
            field:
              type: string
              description: Dotted chute scene field, e.g. contacts.kt_over_kn.
            low:
              description: The level of the design's -1 rows.
            high:
              description: The level of the design's +1 rows.
      analysis:
        type: object
        additionalProperties: false
        description: How each run's response is measured (granmix.measure.layer.measure_run and select_bins).
        default: {}
        properties:
          t_start:
            type: number
            description: Simulated time before which frames are not used, s.
            minimum: 0
            default: 0.5
          window:
            type: number
            description: Length of the time windows, s.
            exclusiveMinimum: 0
            default: 0.5
          block:
            type: number
            description: Length of the time blocks whose means give the errors, s.
            exclusiveMinimum: 0
            default: 0.05
          bin_width:
            type: number
            description: Thickness of the bins normal to the base, in large diameters.
            exclusiveMinimum: 0
            default: 1.0
          c_l_range:
            type: array
            description: Bins whose local c_l lies in [low, high] make the response.
            items: {type: number, minimum: 0, maximum: 1}
            minItems: 2
            maxItems: 2
            default: [0.02, 0.3]
      ranks:
        type: integer
        description: MPI ranks per LIGGGHTS run.
        minimum: 1
        default: 1
      mpi:
        type: string
        description: MPI launcher of the workflow's chute runs (the SLURM profile replaces it with srun).
        minLength: 1
        default: mpiexec --bind-to none
