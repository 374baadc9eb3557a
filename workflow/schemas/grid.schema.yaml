$schema: "https://json-schema.org/draft/2020-12/schema"
$id: "granmix/grid.schema.yaml"
title: granmix parameter grid
description: >
  A parameter grid for the workflow (docs/workflow.md): one scene, and series of cases
  that each change some of its fields. Every case is resolved through the scene schema
  (workflow/schemas/scene.schema.yaml) by granmix.grids.cases, so a case with an unknown scene
  field or a value out of range is refused before any job starts. Paths are relative
  to the directory the workflow runs in (the repository root by default).
type: object
additionalProperties: false
required: [grid, series]
properties:
  grid:
    type: string
    description: >
      Name of the grid; its results go to results/<grid>/. Letters, digits, '_' and
      '-' only.
    pattern: "^[A-Za-z0-9_-]+$"
    maxLength: 64
  description:
    type: string
    description: Free text saying what the grid is for; not used in any computation.
  scene_type:
    type: string
    enum: [heap, chute]
    description: >
      The scene type of every case (granmix.scenes.types): the bounded heap of the
      source study (heap, the default) or the periodic chute of the calibration (chute).
      Points and overrides are checked against that type's schema.
    default: heap
  scene:
    type: string
    description: >
      The scene every case starts from: a preset (paper, demo, tiny; heap only) or the
      path of a scene YAML file of the grid's scene type.
    minLength: 1
    default: demo
  overrides:
    type: object
    description: >
      Scene fields applied to every case, as a nested mapping in the layout of the scene
      schema (e.g. {run: {duration: 2}}); checked against the scene schema.
    default: {}
  ranks:
    type: integer
    description: >
      MPI ranks of each LIGGGHTS run (the simulation rule's `tasks` resource). Locally
      each rank takes one of the cores given to snakemake.
    minimum: 1
    maximum: 4096
    default: 1
  mpi:
    type: string
    description: >
      Launcher of the LIGGGHTS runs (the simulation rule's `mpi` resource), called as
      `<mpi> -n <ranks> liggghts ...`. The SLURM profile replaces it with srun.
    minLength: 1
    default: mpiexec
  coefficients:
    type:
      - string
      - "null"
    description: >
      Coefficient set whose model curves are drawn on the figures: the name of a set
      shipped with granmix (granmix/data/coefficients/<name>.yaml, e.g.
      granmix-deposit-v2) or the path of a YAML file in the format of
      docs/coefficients.md. null draws none and says so in the legends. The file must
      exist and be valid when the workflow starts.
    minLength: 1
    default: null
  equilibrium_map:
    type: object
    additionalProperties: false
    description: Axes of the equilibrium-map figure.
    default: {}
    properties:
      R_rho_range:
        type: array
        description: Density-ratio axis [min, max] (default the coefficient set's validity range, else 0.1 to 10).
        items: {type: number, exclusiveMinimum: 0, maximum: 20}
        minItems: 2
        maxItems: 2
      R_d_range:
        type: array
        description: Size-ratio axis [min, max] (default the coefficient set's validity range, else 1 to 3).
        items: {type: number, minimum: 1, maximum: 5}
        minItems: 2
        maxItems: 2
  series:
    type: array
    description: >
      Series of cases; each series has one offset map and one profile figure. The cases
      of a series are the points of `points` and the Cartesian product of `product`;
      a case listed twice is run once. A series must yield at least one case, and (for
      the heap) its cases must share one feed c_l, the one its offset map shows; both
      are checked by granmix.grids.cases when the grid loads.
    minItems: 1
    items:
      type: object
      additionalProperties: false
      required: [name]
      properties:
        name:
          type: string
          description: Name of the series, used in figure file names. Letters, digits, '_', '.' and '-'.
          pattern: "^[A-Za-z0-9_.-]+$"
          maxLength: 64
        description:
          type: string
          description: Free text; not used in any computation.
        overrides:
          type: object
          description: >
            Scene fields applied to every case of the series on top of the grid's
            overrides, nested as in the scene schema (e.g. {feed: {c_l: 0.1}}).
          default: {}
        product:
          type: object
          description: >
            Dotted scene fields (section.field, e.g. species.R_rho) mapped to lists of
            values; every combination is a case.
          propertyNames:
            pattern: "^(geometry|species|feed|mixture|packing|contacts|run|outputs)\\.[A-Za-z_]+$"
          additionalProperties:
            type: array
            minItems: 1
            items:
              type: [number, boolean]
        points:
          type: array
          description: >
            Explicit cases, each a mapping of dotted scene fields to values
            (e.g. {species.R_d: 1.5, species.R_rho: 2}).
          items:
            type: object
            minProperties: 1
            propertyNames:
              pattern: "^(geometry|species|feed|mixture|packing|contacts|run|outputs)\\.[A-Za-z_]+$"
            additionalProperties:
              type: [number, boolean]
        snapshots:
          type: array
          description: >
            Cases of this series to render as snapshots seen through the gap, each given
            by dotted scene fields that must match exactly one case of the series.
          default: []
          items:
            type: object
            minProperties: 1
            propertyNames:
              pattern: "^(geometry|species|feed|mixture|packing|contacts|run|outputs)\\.[A-Za-z_]+$"
            additionalProperties:
              type: [number, boolean]
