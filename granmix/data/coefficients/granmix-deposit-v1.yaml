format: granmix-coefficients/1
name: granmix-deposit-v1
provenance:
  source: granmix heap deposits, 50 training cases of granmix/data/coefficients/granmix-deposit-v1.cases.csv
    (widths 0.1, 0.2 m)
  method: 'The continuum heap model (linear speed profile, each case''s flowing-layer
    depth as its validation table records it: measured for 32 of the 50 training cases,
    the model''s 5 d_l otherwise) inverted: polynomial surfaces of degree 1 in ln
    R_d and 1 in ln R_rho fitted by nonlinear least squares so that the model''s xbar_l
    matches the DEM deposits'' (granmix calibrate fit-deposits), weights 1/(se_dem^2
    + 0.01^2), covariance (J^T J)^-1 scaled by chi2/dof where above 1. An effective
    law: the segregation flux a continuum heap needs to build the DEM deposits, not
    a measured segregation velocity.'
  date: '2026-12-22'
  engine: LIGGGHTS-PUBLIC 3.8.0 (Debian package liggghts, Open MPI)
  scene: granmix heap presets demo, demo-x2, paper (the training cases' scene column,
    with their overrides)
  notes: 'Fit: chi2 = 175.2 over 42 degrees of freedom, RMS(model - DEM) 0.0285 over
    the 50 training cases; held-out widths 0.4 m: RMS 0.0347 over 18 cases. The covariance
    is kept whole: both surfaces'' blocks and their cross-covariance (C_12_cov; correlations
    of C_1''s with C_2''s coefficients up to 0.76 in magnitude). Regenerate: granmix
    calibrate fit-deposits granmix/data/coefficients/granmix-deposit-v1.cases.csv
    -o granmix-deposit-v1.yaml --start granmix-heap-v1 --hold-out-width 0.4.'
  validation: 'granmix validate, 2026-12-25. RMS(model - DEM) xbar_l, exponential
    profile: 0.031 over all heap cases (48, mean difference -0.010); 0.034 over the
    40 cm cases (16, mean difference -0.028). RMS(model - DEM) xbar_l, linear profile:
    0.030 over all heap cases (69, mean difference -0.006); 0.034 over the 40 cm cases
    (19, mean difference -0.013). Crossing density ratio at feed c_l = 0.1 (linear
    profile): R_d 1.5 at 10 cm: DEM 2.50 (2.27-2.69), set 2.30; R_d 1.25 at 20 cm:
    DEM 1.98 (1.87-2.14), set 2.01; R_d 1.5 at 20 cm: DEM 2.41 (2.28-2.53), set 2.30;
    R_d 2 at 20 cm: DEM 2.70 (2.57-2.83), set 2.61; R_d 2.5 at 20 cm: DEM 2.65 (2.50-2.79),
    set 2.77; R_d 1.5 at 40 cm: DEM 2.38 (2.30-2.47), set 2.30; R_d 2 at 40 cm: DEM
    2.82 (2.71-2.96), set 2.61. Figures: scatter docs/validation/validation.png, cases
    docs/validation/cases.csv, crossings docs/validation/crossings.csv, figure 1 docs/validation/map40.png,
    figure 2 docs/validation/equilibrium-dem.png.'
validity:
  R_d:
  - 1.25
  - 2.5
  R_rho:
  - 1.0
  - 4.0
  c_l:
  - 0.1
  - 0.6
surface:
  kind: polynomial
  C_1:
  - - 0.05013837424919317
    - -0.11360660446773245
  - - 0.3063698882821714
    - -0.3106898698305057
  C_2:
  - - -0.08356675994559673
    - 0.02851067117059109
  - - 0.2579192295839061
    - 0.6087971459533047
  C_1_cov:
  - - 0.0010987666583599262
    - -0.0010125993753679133
    - -0.002172150331801919
    - 0.001986057530375851
  - - -0.001012599375367911
    - 0.0013404910529178642
    - 0.0019804958297755353
    - -0.0024790811352663512
  - - -0.0021721503318019118
    - 0.0019804958297755314
    - 0.0053437548541757085
    - -0.0048579660787439445
  - - 0.001986057530375841
    - -0.002479081135266345
    - -0.004857966078743942
    - 0.005781915055108129
  C_2_cov:
  - - 0.015462460846766609
    - -0.01389184610487682
    - -0.029816565367710858
    - 0.02681615300417322
  - - -0.013891846104876808
    - 0.017543160725831307
    - 0.026833967389024674
    - -0.0338206592959262
  - - -0.02981656536771079
    - 0.026833967389024604
    - 0.07385552169947883
    - -0.06697745460025928
  - - 0.026816153004173133
    - -0.03382065929592612
    - -0.06697745460025929
    - 0.08442483549403125
  C_12_cov:
  - - -0.003115435672727485
    - 0.0028387475698760443
    - 0.006074815484931728
    - -0.005507316389497936
  - - 0.0028452296290808693
    - -0.003684822355172771
    - -0.005510000629377767
    - 0.0069044890956487925
  - - 0.0060813614566759145
    - -0.005507271467553686
    - -0.014959320518670972
    - 0.013557367224151485
  - - -0.005526578109204062
    - 0.006909365992641813
    - 0.013580995464682982
    - -0.016521232832730836
