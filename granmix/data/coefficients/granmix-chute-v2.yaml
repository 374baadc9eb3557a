format: granmix-coefficients/1
name: granmix-chute-v2
provenance:
  source: granmix calibration granmix-chute-v2 (workflow/config/calibration.yaml)
  method: 'Per point: w_l/(gamma_dot d_s) against local c_l in bins normal to the
    base of periodic-chute runs (bins of 1 d_l, windows of 0.5 s from t = 0.5 s, errors
    from 0.05 s blocks; bins with solid fraction >= 0.45 and shear rate >= 0.1 of
    the run''s largest), fitted to (1 - c_l)(C_1 + C_2 c_l) by weighted linear least
    squares, errors scaled by sqrt(chi2/dof) where above 1, Fickian part A gamma_dot
    dbar^2 (dc/dz)/c with A = 0.042 added back. Surfaces: weighted polynomials of
    degree 2 in ln R_d and 2 in ln R_rho through the point values.'
  date: '2026-12-13'
  engine: LIGGGHTS-PUBLIC 3.8.0 (Debian package liggghts, Open MPI)
  scene: 'granmix chute (templates/chute.liggghts.j2, workflow/schemas/chute.schema.yaml):
    periodic length 16 d_l, gap 4 d_l, bed 8 d_l on a base of frozen d_s spheres,
    34 degrees, d_s = 0.002 m, rho_s = 1000 kg/m^3, t_c = 0.0005 s, e = 0.2, mu =
    0.5, dt = t_c/20, 2.5 s of flow per run'
  notes: 'Grid R_d [1.25, 1.5, 2.0, 2.5, 3.0] x R_rho [1.0, 1.5, 2.0, 3.0, 4.0] without
    [[3.0, 3.0], [3.0, 4.0]], initial c_l [0.25, 0.5, 0.75], seeds [1]; held out [[1.75,
    1.25], [1.75, 2.5], [2.75, 3.5]]; seed repeat [[1.5, 1.0], [2.0, 3.0]] with seeds
    [2]. 84 runs, 1.52 h of wall time in total on 1 rank(s) each (median 34 s per
    run). Regenerate: granmix calibrate run workflow/config/calibration.yaml
    -w WORKDIR && granmix calibrate measure workflow/config/calibration.yaml
    -w WORKDIR -o granmix-chute-v2.bins.csv && granmix calibrate fit workflow/config/calibration.yaml
    granmix-chute-v2.bins.csv -o granmix-chute-v2.yaml (the fit alone from the shipped
    bins table needs only the last step). Point fits: (R_d=1.25, R_rho=1): C_1=0.0984+-0.0187,
    C_2=-0.0249+-0.0341, chi2/dof=2.09; (R_d=1.25, R_rho=1.5): C_1=0.0313+-0.0174,
    C_2=0.0573+-0.0325, chi2/dof=1.76; (R_d=1.25, R_rho=2): C_1=0.0100+-0.0175, C_2=0.0577+-0.0330,
    chi2/dof=1.72; (R_d=1.25, R_rho=3): C_1=-0.0618+-0.0183, C_2=0.1573+-0.0340, chi2/dof=1.72;
    (R_d=1.25, R_rho=4): C_1=-0.0944+-0.0154, C_2=0.1655+-0.0295, chi2/dof=1.21; (R_d=1.5,
    R_rho=1): C_1=0.1181+-0.0155, C_2=0.0606+-0.0301, chi2/dof=1.91; (R_d=1.5, R_rho=1.5):
    C_1=0.0969+-0.0153, C_2=0.0550+-0.0302, chi2/dof=1.76; (R_d=1.5, R_rho=2): C_1=0.0171+-0.0172,
    C_2=0.1911+-0.0335, chi2/dof=1.82; (R_d=1.5, R_rho=3): C_1=-0.0007+-0.0162, C_2=0.1562+-0.0319,
    chi2/dof=1.45; (R_d=1.5, R_rho=4): C_1=-0.0582+-0.0173, C_2=0.1927+-0.0327, chi2/dof=1.52;
    (R_d=2, R_rho=1): C_1=0.1718+-0.0221, C_2=0.1397+-0.0457, chi2/dof=3.64; (R_d=2,
    R_rho=1.5): C_1=0.1036+-0.0219, C_2=0.1927+-0.0453, chi2/dof=3.60; (R_d=2, R_rho=2):
    C_1=0.0410+-0.0253, C_2=0.2657+-0.0515, chi2/dof=4.86; (R_d=2, R_rho=3): C_1=-0.0986+-0.0268,
    C_2=0.4808+-0.0581, chi2/dof=4.47; (R_d=2, R_rho=4): C_1=-0.1310+-0.0206, C_2=0.4868+-0.0446,
    chi2/dof=3.09; (R_d=2.5, R_rho=1): C_1=0.1460+-0.0368, C_2=0.2830+-0.0770, chi2/dof=9.71;
    (R_d=2.5, R_rho=1.5): C_1=0.0551+-0.0379, C_2=0.4239+-0.0896, chi2/dof=11.57;
    (R_d=2.5, R_rho=2): C_1=-0.0861+-0.0463, C_2=0.6888+-0.1059, chi2/dof=12.93; (R_d=2.5,
    R_rho=3): C_1=-0.2200+-0.0318, C_2=0.8658+-0.0734, chi2/dof=5.42; (R_d=2.5, R_rho=4):
    C_1=-0.2541+-0.0301, C_2=0.8574+-0.0689, chi2/dof=5.25; (R_d=3, R_rho=1): C_1=0.1583+-0.0478,
    C_2=0.3276+-0.1016, chi2/dof=18.12; (R_d=3, R_rho=1.5): C_1=0.0005+-0.0517, C_2=0.5522+-0.1244,
    chi2/dof=19.60; (R_d=3, R_rho=2): C_1=-0.1819+-0.0529, C_2=0.8944+-0.1331, chi2/dof=17.11.'
validity:
  R_d:
  - 1.25
  - 3.0
  R_rho:
  - 1.0
  - 4.0
  c_l:
  - 0.033
  - 1.0
  mass_ratio: 62.5
surface:
  kind: polynomial
  C_1:
  - - 0.030453739362855028
    - -0.2369722042667775
    - 0.04620331833939792
  - - 0.3127933119317106
    - 0.661332958640728
    - -0.2682293819766592
  - - -0.17157049737620622
    - -0.8424983886073425
    - 0.24675402165290908
  C_2:
  - - -0.081729691719757
    - 0.37694188882234153
    - -0.08069433063168285
  - - 0.26825733494184195
    - -1.2632703106954475
    - 0.29279647662164987
  - - 0.08411514639112368
    - 1.5434928575616207
    - -0.24349716983241268
