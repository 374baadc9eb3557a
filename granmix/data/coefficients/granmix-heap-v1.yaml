format: granmix-coefficients/1
name: granmix-heap-v1
provenance:
  source: granmix heap calibration heap-calibration (workflow/config/heap-calibration.yaml),
    bins granmix/data/coefficients/granmix-heap-v1.bins.csv
  method: 'Per point: w_l/(gamma_dot d_s) against local c_l in bins along and normal
    to the fitted free surface of the steady flowing layer of bounded heaps (granmix
    calibrate measure-heap: bins one large diameter deep from the surface, from each
    run''s steady start, errors from time blocks), both feeds of a point pooled; bins
    with solid fraction >= 0.45 and shear rate >= 0.1 of the run''s largest, in along-surface
    bins starting 0.02 m or more from the feed wall (the feed region left out), fitted
    to (1 - c_l)(C_1 + C_2 c_l) by weighted linear least squares, errors scaled by
    sqrt(chi2/dof) where above 1, diffusion part added back. Surfaces: weighted polynomials
    of degree 1 in ln R_d and 1 in ln R_rho.'
  date: '2026-12-22'
  engine: LIGGGHTS-PUBLIC 3.8.0 (Debian package liggghts, Open MPI)
  scene: granmix heap preset paper with the grid's overrides (workflow/config/heap-calibration.yaml)
  notes: 'Width check at local c_l = 0.1, full-width heap against the fit: (R_d=1.5,
    R_rho=1): y=0.1044+-0.0182 against 0.0590+-0.0151 (z=+1.9); (R_d=1.5, R_rho=2):
    y=0.0249+-0.0246 against 0.0299+-0.0144 (z=-0.2); (R_d=1.5, R_rho=3): y=0.0019+-0.0215
    against -0.0117+-0.0180 (z=+0.5). Regenerate: the runs and measure-heap as the
    header of workflow/config/heap-calibration.yaml gives them (series by series,
    so that a check case another grid shares runs once, in that grid''s results),
    then granmix calibrate fit-heap workflow/config/heap-calibration.yaml granmix/data/coefficients/granmix-heap-v1.bins.csv
    -o granmix-heap-v1.yaml (the fit alone from the committed bins table needs only
    this last step). Point fits: (R_d=1.25, R_rho=1): C_1=0.0602+-0.0161, C_2=-0.0114+-0.0392,
    chi2/dof=1.68, 29 bins; (R_d=1.25, R_rho=2): C_1=-0.0153+-0.0217, C_2=0.1081+-0.0467,
    chi2/dof=1.59, 28 bins; (R_d=1.25, R_rho=3): C_1=-0.0699+-0.0220, C_2=0.1783+-0.0496,
    chi2/dof=2.24, 30 bins; (R_d=1.25, R_rho=4): C_1=-0.1093+-0.0309, C_2=0.2597+-0.0663,
    chi2/dof=3.74, 29 bins; (R_d=1.5, R_rho=1): C_1=0.0466+-0.0211, C_2=0.1890+-0.0526,
    chi2/dof=2.02, 28 bins; (R_d=1.5, R_rho=2): C_1=0.0156+-0.0197, C_2=0.1764+-0.0435,
    chi2/dof=1.60, 28 bins; (R_d=1.5, R_rho=3): C_1=-0.0368+-0.0247, C_2=0.2374+-0.0540,
    chi2/dof=2.37, 27 bins; (R_d=1.5, R_rho=4): C_1=-0.0828+-0.0388, C_2=0.2329+-0.0750,
    chi2/dof=2.28, 23 bins; (R_d=2, R_rho=1): C_1=0.0928+-0.0492, C_2=0.3558+-0.1069,
    chi2/dof=3.83, 19 bins; (R_d=2, R_rho=2): C_1=0.0229+-0.0275, C_2=0.4250+-0.0709,
    chi2/dof=1.47, 20 bins; (R_d=2, R_rho=3): C_1=0.0095+-0.0201, C_2=0.3391+-0.0521,
    chi2/dof=0.84, 20 bins; (R_d=2, R_rho=4): C_1=-0.1085+-0.0267, C_2=0.5334+-0.0584,
    chi2/dof=0.75, 19 bins; (R_d=2.5, R_rho=1): C_1=0.1476+-0.0672, C_2=0.2841+-0.1950,
    chi2/dof=4.30, 17 bins; (R_d=2.5, R_rho=2): C_1=0.0505+-0.0405, C_2=0.4769+-0.0944,
    chi2/dof=1.49, 19 bins; (R_d=2.5, R_rho=3): C_1=-0.0532+-0.0399, C_2=0.6028+-0.1195,
    chi2/dof=0.61, 16 bins; (R_d=2.5, R_rho=4): C_1=-0.1163+-0.0427, C_2=0.6233+-0.0822,
    chi2/dof=0.56, 14 bins.'
  validation: 'granmix validate, 2026-12-25. RMS(model - DEM) xbar_l, exponential
    profile: 0.067 over all heap cases (48, mean difference -0.008); 0.084 over the
    40 cm cases (16, mean difference -0.026). RMS(model - DEM) xbar_l, linear profile:
    0.066 over all heap cases (69, mean difference -0.014); 0.082 over the 40 cm cases
    (19, mean difference -0.024). Crossing density ratio at feed c_l = 0.1 (linear
    profile): R_d 1.5 at 10 cm: DEM 2.50 (2.27-2.69), set 2.40; R_d 1.25 at 20 cm:
    DEM 1.98 (1.87-2.14), set 1.85; R_d 1.5 at 20 cm: DEM 2.41 (2.28-2.53), set 2.40;
    R_d 2 at 20 cm: DEM 2.70 (2.57-2.83), set 3.19; R_d 2.5 at 20 cm: DEM 2.65 (2.50-2.79),
    set 3.74; R_d 1.5 at 40 cm: DEM 2.38 (2.30-2.47), set 2.40; R_d 2 at 40 cm: DEM
    2.82 (2.71-2.96), set 3.19. Figures: scatter docs/validation/validation.png, cases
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
  - 0.008
  - 0.993
surface:
  kind: polynomial
  C_1:
  - - 0.0232925095936789
    - -0.08384548655376871
  - - 0.13260142954790566
    - -0.07604605873052347
  C_2:
  - - -0.13000355108954098
    - 0.14869674642476172
  - - 0.6214389448564583
    - -0.04960533024312941
  C_1_cov:
  - - 0.0006417233427707034
    - -0.0005907875047279674
    - -0.0014257518354450873
    - 0.0012931051826583285
  - - -0.0005907875047279675
    - 0.0008629033557111795
    - 0.001283650959315113
    - -0.0016777208037179632
  - - -0.0014257518354450875
    - 0.0012836509593151131
    - 0.004017759048082056
    - -0.0035941921839417247
  - - 0.001293105182658329
    - -0.0016777208037179637
    - -0.0035941921839417247
    - 0.004225096845451661
  C_2_cov:
  - - 0.0035447342658340075
    - -0.003206042268219221
    - -0.007911897842518495
    - 0.007003055412531525
  - - -0.00320604226821922
    - 0.00433362099017084
    - 0.006948917805145437
    - -0.008503564920497128
  - - -0.007911897842518495
    - 0.006948917805145437
    - 0.022302823040035634
    - -0.019374313880383496
  - - 0.007003055412531525
    - -0.008503564920497126
    - -0.019374313880383496
    - 0.021587645240524627
