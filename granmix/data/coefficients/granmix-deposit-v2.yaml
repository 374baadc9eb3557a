format: granmix-coefficients/1
name: granmix-deposit-v2
provenance:
  source: granmix heap deposits, 69 training cases of granmix/data/coefficients/granmix-deposit-v2.cases.csv
    (widths 0.1, 0.2, 0.4 m)
  method: 'The continuum heap model (linear speed profile, each case''s flowing-layer
    depth as its validation table records it: measured for 50 of the 69 training cases,
    the model''s 5 d_l otherwise) inverted: polynomial surfaces of degree 1 in ln
    R_d and 1 in ln R_rho and the mixture diffusion constant A fitted by nonlinear
    least squares so that the model''s xbar_l matches the DEM deposits'' (granmix
    calibrate fit-deposits), weights 1/(se_dem^2 + 0.01^2), covariance (J^T J)^-1
    scaled by chi2/dof where above 1. An effective law: the segregation flux a continuum
    heap needs to build the DEM deposits, not a measured segregation velocity.'
  date: '2026-12-25'
  engine: LIGGGHTS-PUBLIC 3.8.0 (Debian package liggghts, Open MPI)
  scene: granmix heap presets demo, demo-x2, paper (the training cases' scene column,
    with their overrides)
  notes: 'Fit: chi2 = 195.4 over 60 degrees of freedom, RMS(model - DEM) 0.0241 over
    the 69 training cases; no case held out. Leave-one-point-out at 0.4 m (each mixture
    of that length refitted without it and predicted): RMS 0.0210 over 19 cases. The
    diffusion constant A of D = A gamma_dot dbar^2 was fitted with them: A = 0.358
    +- 0.102 (the model''s 0.042 without the fit). The covariance is kept whole: both
    surfaces'' blocks and their cross-covariance (C_12_cov; correlations of C_1''s
    with C_2''s coefficients up to 0.81 in magnitude). Regenerate: granmix calibrate
    fit-deposits granmix/data/coefficients/granmix-deposit-v2.cases.csv -o granmix-deposit-v2.yaml
    --start granmix-heap-v1 --fit-diffusion --cross-validate-width 0.4.'
  validation: 'granmix validate, 2026-12-25. RMS(model - DEM) xbar_l, exponential
    profile: 0.028 over all heap cases (48, mean difference -0.004); 0.031 over the
    40 cm cases (16, mean difference -0.017). RMS(model - DEM) xbar_l, linear profile:
    0.024 over all heap cases (69, mean difference +0.000); 0.017 over the 40 cm cases
    (19, mean difference -0.008). Crossing density ratio at feed c_l = 0.1 (linear
    profile): R_d 1.5 at 10 cm: DEM 2.50 (2.27-2.69), set 2.41; R_d 1.25 at 20 cm:
    DEM 1.98 (1.87-2.14), set 2.01; R_d 1.5 at 20 cm: DEM 2.41 (2.28-2.53), set 2.41;
    R_d 2 at 20 cm: DEM 2.70 (2.57-2.83), set 2.75; R_d 2.5 at 20 cm: DEM 2.65 (2.50-2.79),
    set 2.91; R_d 1.5 at 40 cm: DEM 2.38 (2.30-2.47), set 2.41; R_d 2 at 40 cm: DEM
    2.82 (2.71-2.96), set 2.75. Figures: scatter docs/validation/validation.png, cases
    docs/validation/cases.csv, crossings docs/validation/crossings.csv, figure 1 docs/validation/map40.png,
    figure 2 docs/validation/equilibrium-dem.png.'
validity:
  R_d:
  - 1.25
  - 2.5
  R_rho:
  - 1.0
  - 4.24
  c_l:
  - 0.1
  - 0.6
diffusion:
  A: 0.35787785057140636
  A_se: 0.10247316481880403
surface:
  kind: polynomial
  C_1:
  - - 0.0025105036413805635
    - -0.09175901154414616
  - - 0.6685698171257405
    - -0.6387752500078159
  C_2:
  - - 0.013189607454553534
    - -0.10218108967712544
  - - -0.09546844582059427
    - 1.2916082426752122
  C_1_cov:
  - - 0.001798067344288717
    - -0.0016162996804677285
    - -0.00450449864050054
    - 0.004179486407623239
  - - -0.0016162996804677389
    - 0.0018631606631513522
    - 0.0034267993441365312
    - -0.0038087368986299192
  - - -0.0045044986405004825
    - 0.0034267993441364415
    - 0.01880457382578828
    - -0.01785134380378593
  - - 0.004179486407623196
    - -0.0038087368986298438
    - -0.017851343803785984
    - 0.018414542273385265
  C_2_cov:
  - - 0.024228081149691133
    - -0.022231613322492873
    - -0.049289487405955436
    - 0.04640144544193443
  - - -0.022231613322492887
    - 0.027813625891497676
    - 0.04564066588672034
    - -0.06007914748032411
  - - -0.04928948740595524
    - 0.0456406658867201
    - 0.12448312770557482
    - -0.12236284722051245
  - - 0.04640144544193411
    - -0.060079147480323704
    - -0.12236284722051219
    - 0.17765505261810766
  C_12_cov:
  - - -0.005048366832770817
    - 0.004744449124528175
    - 0.010925489149007117
    - -0.010914083470861568
  - - 0.004556439820944219
    - -0.0053596581706429535
    - -0.009488553713477758
    - 0.010874197379869647
  - - 0.011719574210060495
    - -0.012262947109298017
    - -0.031978153563226364
    - 0.04290352813320788
  - - -0.010799649641944329
    - 0.013752108833854979
    - 0.029598765295558764
    - -0.04613664281906171
