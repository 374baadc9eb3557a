format: granmix-coefficients/1
name: granmix-chute-v1
provenance:
  source: granmix calibration granmix-chute-v1 (workflow/config/calibration-quick.yaml)
  method: 'Per point: w_l/(gamma_dot d_s) against local c_l in bins normal to the
    base of periodic-chute runs (bins of 1 d_l, windows of 0.5 s from t = 0.5 s, errors
    from 0.05 s blocks; bins with solid fraction >= 0.45 and shear rate >= 0.1 of
    the run''s largest), fitted to (1 - c_l)(C_1 + C_2 c_l) by weighted linear least
    squares, errors scaled by sqrt(chi2/dof) where above 1, Fickian part A gamma_dot
    dbar^2 (dc/dz)/c with A = 0.042 added back. Surfaces: weighted polynomials of
    degree 2 in ln R_d and 1 in ln R_rho through the point values.'
  date: '2026-12-13'
  engine: LIGGGHTS-PUBLIC 3.8.0 (Debian package liggghts, Open MPI)
  scene: 'granmix chute (templates/chute.liggghts.j2, workflow/schemas/chute.schema.yaml):
    periodic length 16 d_l, gap 4 d_l, bed 8 d_l on a base of frozen d_s spheres,
    34 degrees, d_s = 0.002 m, rho_s = 1000 kg/m^3, t_c = 0.0005 s, e = 0.2, mu =
    0.5, dt = t_c/20, 2.5 s of flow per run'
  notes: 'Grid R_d [1.25, 1.5, 2.0] x R_rho [1.0, 2.0, 3.0, 4.0], initial c_l [0.25,
    0.5, 0.75], seeds [1]; held out [[1.5, 1.5], [1.75, 2.0], [2.0, 2.5]]; seed repeat
    [[1.5, 1.0], [2.0, 3.0]] with seeds [2]. 51 runs, 2.21 h of wall time in total
    on 1 rank(s) each (median 142 s per run). Regenerate: granmix calibrate run workflow/config/calibration-quick.yaml
    -w WORKDIR && granmix calibrate measure workflow/config/calibration-quick.yaml
    -w WORKDIR -o granmix-chute-v1.bins.csv && granmix calibrate fit workflow/config/calibration-quick.yaml
    granmix-chute-v1.bins.csv -o granmix-chute-v1.yaml (the fit alone from the shipped
    bins table needs only the last step). Point fits: (R_d=1.25, R_rho=1): C_1=0.0984+-0.0187,
    C_2=-0.0249+-0.0341, chi2/dof=2.09; (R_d=1.25, R_rho=2): C_1=0.0100+-0.0175, C_2=0.0577+-0.0330,
    chi2/dof=1.72; (R_d=1.25, R_rho=3): C_1=-0.0618+-0.0183, C_2=0.1573+-0.0340, chi2/dof=1.72;
    (R_d=1.25, R_rho=4): C_1=-0.0944+-0.0154, C_2=0.1655+-0.0295, chi2/dof=1.21; (R_d=1.5,
    R_rho=1): C_1=0.1181+-0.0155, C_2=0.0606+-0.0301, chi2/dof=1.91; (R_d=1.5, R_rho=2):
    C_1=0.0171+-0.0172, C_2=0.1911+-0.0335, chi2/dof=1.82; (R_d=1.5, R_rho=3): C_1=-0.0007+-0.0162,
    C_2=0.1562+-0.0319, chi2/dof=1.45; (R_d=1.5, R_rho=4): C_1=-0.0582+-0.0173, C_2=0.1927+-0.0327,
    chi2/dof=1.52; (R_d=2, R_rho=1): C_1=0.1718+-0.0221, C_2=0.1397+-0.0457, chi2/dof=3.64;
    (R_d=2, R_rho=2): C_1=0.0410+-0.0253, C_2=0.2657+-0.0515, chi2/dof=4.86; (R_d=2,
    R_rho=3): C_1=-0.0986+-0.0268, C_2=0.4808+-0.0581, chi2/dof=4.47; (R_d=2, R_rho=4):
    C_1=-0.1310+-0.0206, C_2=0.4868+-0.0446, chi2/dof=3.09.'
  validation: 'granmix validate, 2026-12-25. RMS(model - DEM) xbar_l, exponential
    profile: 0.056 over all heap cases (48, mean difference -0.011); 0.068 over the
    40 cm cases (16, mean difference -0.007). RMS(model - DEM) xbar_l, linear profile:
    0.054 over all heap cases (69, mean difference -0.012); 0.062 over the 40 cm cases
    (19, mean difference -0.003). Crossing density ratio at feed c_l = 0.1 (linear
    profile): R_d 1.5 at 10 cm: DEM 2.50 (2.27-2.69), set 3.02; R_d 1.25 at 20 cm:
    DEM 1.98 (1.87-2.14), set 2.17; R_d 1.5 at 20 cm: DEM 2.41 (2.28-2.53), set 3.02;
    R_d 2 at 20 cm: DEM 2.70 (2.57-2.83), set 2.58; R_d 2.5 at 20 cm: DEM 2.65 (2.50-2.79),
    set 2.07; R_d 1.5 at 40 cm: DEM 2.38 (2.30-2.47), set 3.02; R_d 2 at 40 cm: DEM
    2.82 (2.71-2.96), set 2.59. Figures: scatter docs/validation/validation.png, cases
    docs/validation/cases.csv, crossings docs/validation/crossings.csv, figure 1 docs/validation/map40.png,
    figure 2 docs/validation/equilibrium-dem.png.'
validity:
  R_d:
  - 1.25
  - 2.0
  R_rho:
  - 1.0
  - 4.0
  c_l:
  - 0.058
  - 0.999
surface:
  kind: polynomial
  C_1:
  - - 0.10966035998026147
    - -0.2619452053901945
  - - -0.10263236149379651
    - 0.7692897523520159
  - - 0.28632678505560705
    - -1.0340127943253918
  C_2:
  - - -0.23505857456288481
    - 0.39402036591470857
  - - 1.1199088446494265
    - -1.5524151594995814
  - - -0.8584149594476109
    - 1.9726807391650212
  C_1_cov:
  - - 0.005020424621232622
    - -0.004348770141165078
    - -0.02381280494993865
    - 0.02067637564926914
    - 0.024486490099518338
    - -0.02126931760174075
  - - -0.004348770141165089
    - 0.005329449879092577
    - 0.020676375649269142
    - -0.02564457685477266
    - -0.021269317601740733
    - 0.02651998902847424
  - - -0.023812804949938742
    - 0.02067637564926919
    - 0.11847548155527425
    - -0.10309813621811349
    - -0.12539898544689634
    - 0.10911539264074434
  - - 0.020676375649269274
    - -0.02564457685477276
    - -0.10309813621811362
    - 0.129365300862674
    - 0.10911539264074438
    - -0.13753334671179607
  - - 0.02448649009951854
    - -0.021269317601740896
    - -0.1253989854468968
    - 0.10911539264074474
    - 0.1363711487125101
    - -0.11857782740674115
  - - -0.021269317601740976
    - 0.026519989028474435
    - 0.10911539264074485
    - -0.1375333467117965
    - -0.11857782740674115
    - 0.15002072568658753
  C_2_cov:
  - - 0.017812345963639047
    - -0.015441859991953638
    - -0.08574504670325993
    - 0.0744474688996474
    - 0.08912728882176978
    - -0.07739480928654432
  - - -0.015441859991953456
    - 0.019160529335520673
    - 0.07444746889964654
    - -0.09326815941684052
    - -0.07739480928654327
    - 0.09742085685404533
  - - -0.08574504670326004
    - 0.07444746889964757
    - 0.4331513300852393
    - -0.376587777996092
    - -0.46378943698781333
    - 0.40314748175165255
  - - 0.07444746889964665
    - -0.09326815941684066
    - -0.37658777799608756
    - 0.47615266613562757
    - 0.4031474817516476
    - -0.5118785575115645
  - - 0.08912728882177001
    - -0.07739480928654446
    - -0.4637894369878137
    - 0.40314748175165305
    - 0.5112025595205041
    - -0.44407389136412817
  - - -0.07739480928654355
    - 0.09742085685404553
    - 0.4031474817516483
    - -0.5118785575115651
    - -0.44407389136412295
    - 0.5660383038505272
