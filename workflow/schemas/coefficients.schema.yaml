$schema: "https://json-schema.org/draft/2020-12/schema"
$id: "granmix/coefficients.schema.yaml"
title: granmix segregation-model coefficient set
description: >
  C_1(R_d, R_rho) and C_2(R_d, R_rho) of the segregation velocity
  w_l = gamma_dot d_s (1 - c_l)(C_1 + C_2 c_l), with the provenance that says how
  they were obtained and the range over which they are valid. See docs/coefficients.md.
type: object
additionalProperties: false
required: [format, name, provenance, validity, surface]
properties:
  format:
    description: File-format identifier; must be exactly this string.
    const: granmix-coefficients/1
  name:
    description: Short label of the set, used in figure legends and command output.
    type: string
    minLength: 1
  provenance:
    description: Where the numbers came from. Every field is required and must be non-empty.
    type: object
    additionalProperties: false
    required: [source, method, date, engine, scene]
    properties:
      source:
        description: Who or what produced the set (a publication with its reference, or a granmix calibration run with its id).
        type: string
        minLength: 1
      method:
        description: How the values were obtained (for example the fit of w_l/(gamma_dot d_s) against c_l in DEM heap flows, and the smoothing used).
        type: string
        minLength: 1
      date:
        description: Date the set was produced, ISO 8601 (YYYY-MM-DD).
        type: string
        pattern: "^[0-9]{4}-[0-9]{2}-[0-9]{2}$"
      engine:
        description: DEM engine and version the calibration used (for example "LIGGGHTS-PUBLIC 3.8.0"), or "none" for a synthetic set.
        type: string
        minLength: 1
      scene:
        description: Scene of the calibration runs (heap or chute, its geometry and contact parameters, or a scene id).
        type: string
        minLength: 1
      notes:
        description: Optional free text (residuals of the fit, caveats).
        type: string
      validation:
        description: >-
          Optional: how the set predicts granmix's own heap DEM, as `granmix validate --record`
          writes it (RMS of the model's xbar_l against the DEM's over the heap cases, the
          crossing density ratios at feed c_l = 0.1, the figures).
        type: string
  diffusion:
    description: >-
      Optional: the constant A of the mixture diffusion D = A gamma_dot dbar^2 that the set was
      fitted with (dimensionless; granmix calibrate fit-deposits --fit-diffusion). The continuum
      model uses it whenever it uses this set; without this block it uses A = 0.042
      (Schlick et al. 2015).
    type: object
    additionalProperties: false
    required: [A]
    properties:
      A:
        description: Diffusion constant A (dimensionless, > 0).
        type: number
        exclusiveMinimum: 0
      A_se:
        description: Its standard error from the fit (dimensionless, >= 0).
        type: number
        minimum: 0
  validity:
    description: Closed ranges over which the set was calibrated; evaluating outside them warns.
    type: object
    additionalProperties: false
    required: [R_d, R_rho, c_l]
    properties:
      R_d:
        description: "[min, max] of the size ratio d_l/d_s (dimensionless, >= 1)."
        type: array
        items: {type: number, minimum: 1}
        minItems: 2
        maxItems: 2
      R_rho:
        description: "[min, max] of the density ratio rho_l/rho_s (dimensionless, > 0)."
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 2
        maxItems: 2
      c_l:
        description: "[min, max] of the large-particle volume concentration covered by the calibration (in [0, 1])."
        type: array
        items: {type: number, minimum: 0, maximum: 1}
        minItems: 2
        maxItems: 2
      mass_ratio:
        description: >-
          Optional upper bound of the particle mass ratio R_rho R_d^3 (dimensionless) over
          which the set was calibrated, for a calibrated region that is the R_d x R_rho
          rectangle without its heavy corner.
        type: number
        exclusiveMinimum: 0
  surface:
    description: The coefficient surfaces, either tabulated on a grid or as polynomials in ln R_d and ln R_rho.
    oneOf:
      - type: object
        description: Values on a rectangular grid, interpolated by an interpolating spline (degree min(3, n-1) per axis) in (ln R_d, ln R_rho).
        additionalProperties: false
        required: [kind, interpolation, R_d, R_rho, C_1, C_2]
        properties:
          kind:
            description: Surface kind.
            const: grid
          interpolation:
            description: Interpolation rule; spline-ln is the interpolating bicubic spline in (ln R_d, ln R_rho).
            enum: [spline-ln]
          R_d:
            description: Strictly increasing size ratios of the grid rows (dimensionless, >= 1).
            type: array
            items: {type: number, minimum: 1}
            minItems: 2
          R_rho:
            description: Strictly increasing density ratios of the grid columns (dimensionless, > 0).
            type: array
            items: {type: number, exclusiveMinimum: 0}
            minItems: 2
          C_1:
            description: C_1 values (dimensionless), one row per R_d value, one column per R_rho value.
            type: array
            items: {type: array, items: {type: number}}
          C_2:
            description: C_2 values (dimensionless), same layout as C_1.
            type: array
            items: {type: array, items: {type: number}}
      - type: object
        description: "Polynomials C = sum_ij a[i][j] (ln R_d)^i (ln R_rho)^j."
        additionalProperties: false
        required: [kind, C_1, C_2]
        properties:
          kind:
            description: Surface kind.
            const: polynomial
          C_1:
            description: Matrix a[i][j] of C_1 (dimensionless); row i is the power of ln R_d, column j the power of ln R_rho.
            type: array
            minItems: 1
            items: {type: array, minItems: 1, items: {type: number}}
          C_2:
            description: Matrix a[i][j] of C_2 (dimensionless), same layout as C_1.
            type: array
            minItems: 1
            items: {type: array, minItems: 1, items: {type: number}}
          C_1_cov:
            description: >-
              Optional covariance of C_1's coefficients from the fit that made them, flattened row-major
              (K x K for K coefficients; dimensionless squared). With C_2_cov it gives the set's errors
              (granmix validate's model error bars).
            type: array
            items: {type: array, items: {type: number}}
          C_2_cov:
            description: Optional covariance of C_2's coefficients, as C_1_cov.
            type: array
            items: {type: array, items: {type: number}}
          C_12_cov:
            description: >-
              Optional cross-covariance of C_1's coefficients (rows) with C_2's (columns), K x K, when
              one fit made both surfaces (granmix calibrate fit-deposits); needs C_1_cov and C_2_cov.
              Without it the two surfaces' errors are taken as independent.
            type: array
            items: {type: array, items: {type: number}}
