$schema: "https://json-schema.org/draft/2020-12/schema"
$id: "granmix/accuracy.schema.yaml"
title: granmix cost-accuracy study
description: >
  The error-against-run-time study (docs/accuracy.md): a few representative points, each
  run at a reference setting, and three axes that change one setting at a time --
  simulated duration (one run analysed at increasing end times), time step
  N = t_c / dt, and heap size. granmix.studies.accuracy.study resolves every run through the scene
  schema before any job starts. Paths are relative to the directory the workflow runs in.
type: object
additionalProperties: false
required: [study, points, duration, timestep, scale]
$defs:
  dotted:
    type: object
    description: Dotted scene fields (section.field) mapped to values.
    minProperties: 1
    propertyNames:
      pattern: "^(geometry|species|feed|contacts|run|outputs)\\.[A-Za-z_]+$"
    additionalProperties:
      type: [number, boolean]
  point_names:
    type: array
    description: Names of entries of `points`.
    minItems: 1
    uniqueItems: true
    items: {type: string}
properties:
  study:
    type: string
    description: Name of the study; its results go to results/<study>/. Letters, digits, '_' and '-'.
    pattern: "^[A-Za-z0-9_-]+$"
    maxLength: 64
  description:
    type: string
    description: Free text saying what the study is for; not used in any computation.
  scene:
    type: string
    description: The scene every run starts from (a preset or a scene YAML file).
    minLength: 1
    default: demo
  overrides:
    type: object
    description: >
      Scene fields applied to every run (nested as in the scene schema); they set the
      reference duration and time step of the study.
    default: {}
  ranks:
    type: integer
    description: MPI ranks of each LIGGGHTS run; the tables report it as the core count.
    minimum: 1
    maximum: 4096
    default: 1
  mpi:
    type: string
    description: Launcher of the LIGGGHTS runs, called as `<mpi> -n <ranks> liggghts ...`.
    minLength: 1
    default: mpiexec
  band:
    type: number
    description: Half-width of the mixed band of xbar_l - 0.5 that a setting must resolve.
    exclusiveMinimum: 0
    maximum: 0.5
    default: 0.015
  sigmas:
    type: number
    description: >
      A setting resolves the band when |offset - reference offset| + sigmas * uncertainty
      <= band for every point of its axis.
    minimum: 0
    maximum: 5
    default: 2
  points:
    type: object
    description: >
      The representative points, by name (letters, digits, '_', '.', '-'), each a mapping
      of dotted scene fields (e.g. {species.R_rho: 2, feed.c_l: 0.1}).
    minProperties: 1
    propertyNames:
      pattern: "^[A-Za-z0-9_.-]+$"
      maxLength: 32
    additionalProperties: {$ref: "#/$defs/dotted"}
  duration:
    type: object
    additionalProperties: false
    description: >
      Simulated-duration axis: the reference run of each point analysed with the dumps up
      to each end time, as if the run had stopped there.
    required: [points, end_times]
    properties:
      points: {$ref: "#/$defs/point_names"}
      end_times:
        type: array
        description: End times, s of simulated time, each at most the reference duration.
        minItems: 1
        items: {type: number, exclusiveMinimum: 0}
      t_start:
        type: [number, "null"]
        description: >
          Measure the deposit laid down from this time (s) at every end time after it;
          null detects and excludes the start-up transient at each end time, as
          `granmix analyse` does for a run of that duration.
        minimum: 0
        default: null
  timestep:
    type: object
    additionalProperties: false
    description: >
      Time-step axis: each point rerun at N = t_c / dt. Values below the scene
      validation limit are built by the study-only path of granmix.studies.accuracy.study
      (every other scene check still applies) and are never offered to users.
    required: [points, steps_per_collision]
    properties:
      points: {$ref: "#/$defs/point_names"}
      steps_per_collision:
        type: array
        description: Values of N = t_c / dt.
        minItems: 1
        uniqueItems: true
        items: {type: integer, minimum: 4, maximum: 1000}
      end_time:
        type: [number, "null"]
        description: >
          Compare the time steps on the deposit laid down up to this time (s); the runs
          of this axis other than the reference keep the reference's scene (so the same
          box and feed) but are run only up to it. null compares whole runs.
        exclusiveMinimum: 0
        default: null
  scale:
    type: object
    additionalProperties: false
    description: >
      Heap-size axis: each point rerun in each heap, smallest first; the last heap is
      the reference the scaling bias is measured against.
    required: [points, heaps]
    properties:
      points: {$ref: "#/$defs/point_names"}
      heaps:
        type: array
        minItems: 1
        items:
          type: object
          additionalProperties: false
          required: [name]
          properties:
            name:
              type: string
              description: Label of the heap in tables (letters, digits, '_', '.', '-').
              pattern: "^[A-Za-z0-9_.-]+$"
              maxLength: 32
            overrides:
              type: object
              description: "Scene fields of this heap on top of the study's, e.g. {geometry: {width: 0.2}}."
              default: {}
            points:
              description: >
                The points run in this heap (a subset of scale.points; default all of them).
                The first heap, the points' reference, runs every point.
              $ref: "#/$defs/point_names"
            ranks:
              type: integer
              description: MPI ranks of this heap's runs (default the study's ranks).
              minimum: 1
