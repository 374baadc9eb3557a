# The source study's grids (physics brief §6 item 4): the 40 cm `paper` heap (1.5 cm gap,
# bottom at 28°, q = 20 cm^2/s, 40 s of filling), 30 cases at feed c_l = 0.1 and 32 at
# c_l = 0.6 in the (R_d, R_rho) plane, R_d from 1.25 to 3 and R_rho from 1 to 5.
#
# How the points were chosen. They follow a guide curve and lie densest around it; the
# guide was set before the full calibration. The set the figures draw the model curve
# from, granmix-deposit-v2 (docs/calibration.md: R_d 1.25 to 2.5, R_rho 1 to 4.24, feeds
# c_l 0.1 to 0.6), puts the c_l,eq = 0.1 band at R_rho 2.01, 2.41, 2.62, 2.75, 2.91 and
# 3.00 for R_d = 1.25, 1.5, 1.75, 2, 2.5 and 3 (guide: 1.6, 2, 2.4, 2.8, 3.7 and 4.6): it
# rises with R_d, as the guide does, more slowly (the DEM crossings of docs/validation.md
# follow the set). The points with R_d = 3 or R_rho = 5 lie outside the set's validity
# range; their model curve is extrapolated.
#
#   feed c_l = 0.1:  R_rho_guide = 2 (R_d / 1.5)^1.2
#       It passes through the source study's anchor (R_d = 1.5, c_l = 0.1: rising at
#       R_rho = 1, nearly mixed at 2, sinking at 3; brief §3) and rises with R_d, since
#       stronger percolation needs heavier large particles to balance it; the exponent
#       keeps it inside R_rho <= 5 at R_d = 3. Six size ratios, five density ratios
#       each: 0.6 and 0.85 of the guide, the guide, 1.18 and 1.5 of it (above R_rho = 5
#       the upper two are spread evenly between the guide and 5); none below R_rho = 1.
#   feed c_l = 0.6:  R_rho_guide = 2.5 (R_d / 1.5)^0.9
#       With C_2 > 0 (large rise where c_l > c_l,eq, brief §3) a richer feed is mixed
#       only where c_l,eq is higher, i.e. at a larger density ratio than for c_l = 0.1;
#       the guide sits 25 % above the c_l = 0.1 one at R_d = 1.5 and stays inside 5 at
#       R_d = 3. Eight size ratios, four density ratios each: 0.7, 0.9, 1.12 and 1.35 of
#       the guide (capped as above).
#
# A set calibrated over the whole plane should replace the guide: `granmix design --c-l 0.1
# --R-d 2.5 --coefficients FILE` gives the R_rho on its band at each size ratio.
#
# Cost (`granmix cases workflow/config/paper.yaml --plan --retire 1 4 --stop`, docs/cost.md): a
# plain case is about 1.6e5 particles and 1.6e6 steps, 445 core-hours for the grid; the paper
# scene retires its buried deposit (148 core-hours at most), and every case stops itself once
# its class is decided, which the model's offsets price at about 46 core-hours (cases near
# the band run longer: a single 40 cm run cannot claim `mixed`, docs/cost.md).
grid: paper
description: The source study's offset maps, 30 cases at c_l = 0.1 and 32 at c_l = 0.6, in the 40 cm heap.
scene: paper
ranks: 8
mpi: mpiexec
coefficients: granmix-deposit-v2
overrides:
  run: {stop_when: {check_interval: 2, z: 2, se_floor: 0.01, confirm: 2}}
series:
  - name: feed-0.1
    overrides: {feed: {c_l: 0.1}}
    points:
      # R_d = 1.25
      - {species.R_d: 1.25, species.R_rho: 1}
      - {species.R_d: 1.25, species.R_rho: 1.37}
      - {species.R_d: 1.25, species.R_rho: 1.61}
      - {species.R_d: 1.25, species.R_rho: 1.9}
      - {species.R_d: 1.25, species.R_rho: 2.41}
      # R_d = 1.5
      - {species.R_d: 1.5, species.R_rho: 1.2}
      - {species.R_d: 1.5, species.R_rho: 1.7}
      - {species.R_d: 1.5, species.R_rho: 2}
      - {species.R_d: 1.5, species.R_rho: 2.36}
      - {species.R_d: 1.5, species.R_rho: 3}
      # R_d = 1.75
      - {species.R_d: 1.75, species.R_rho: 1.44}
      - {species.R_d: 1.75, species.R_rho: 2.05}
      - {species.R_d: 1.75, species.R_rho: 2.41}
      - {species.R_d: 1.75, species.R_rho: 2.84}
      - {species.R_d: 1.75, species.R_rho: 3.61}
      # R_d = 2
      - {species.R_d: 2, species.R_rho: 1.69}
      - {species.R_d: 2, species.R_rho: 2.4}
      - {species.R_d: 2, species.R_rho: 2.82}
      - {species.R_d: 2, species.R_rho: 3.33}
      - {species.R_d: 2, species.R_rho: 4.24}
      # R_d = 2.5
      - {species.R_d: 2.5, species.R_rho: 2.22}
      - {species.R_d: 2.5, species.R_rho: 3.14}
      - {species.R_d: 2.5, species.R_rho: 3.69}
      - {species.R_d: 2.5, species.R_rho: 4.35}
      - {species.R_d: 2.5, species.R_rho: 5}
      # R_d = 3
      - {species.R_d: 3, species.R_rho: 2.76}
      - {species.R_d: 3, species.R_rho: 3.91}
      - {species.R_d: 3, species.R_rho: 4.59}
      - {species.R_d: 3, species.R_rho: 4.8}
      - {species.R_d: 3, species.R_rho: 5}
    snapshots:
      - {species.R_d: 1.5, species.R_rho: 1.2}
      - {species.R_d: 1.5, species.R_rho: 2}
      - {species.R_d: 1.5, species.R_rho: 3}
  - name: feed-0.6
    overrides: {feed: {c_l: 0.6}}
    points:
      # R_d = 1.25
      - {species.R_d: 1.25, species.R_rho: 1.49}
      - {species.R_d: 1.25, species.R_rho: 1.91}
      - {species.R_d: 1.25, species.R_rho: 2.38}
      - {species.R_d: 1.25, species.R_rho: 2.86}
      # R_d = 1.5
      - {species.R_d: 1.5, species.R_rho: 1.75}
      - {species.R_d: 1.5, species.R_rho: 2.25}
      - {species.R_d: 1.5, species.R_rho: 2.8}
      - {species.R_d: 1.5, species.R_rho: 3.38}
      # R_d = 1.75
      - {species.R_d: 1.75, species.R_rho: 2.01}
      - {species.R_d: 1.75, species.R_rho: 2.58}
      - {species.R_d: 1.75, species.R_rho: 3.22}
      - {species.R_d: 1.75, species.R_rho: 3.88}
      # R_d = 2
      - {species.R_d: 2, species.R_rho: 2.27}
      - {species.R_d: 2, species.R_rho: 2.91}
      - {species.R_d: 2, species.R_rho: 3.63}
      - {species.R_d: 2, species.R_rho: 4.37}
      # R_d = 2.25
      - {species.R_d: 2.25, species.R_rho: 2.52}
      - {species.R_d: 2.25, species.R_rho: 3.24}
      - {species.R_d: 2.25, species.R_rho: 4.03}
      - {species.R_d: 2.25, species.R_rho: 4.86}
      # R_d = 2.5
      - {species.R_d: 2.5, species.R_rho: 2.77}
      - {species.R_d: 2.5, species.R_rho: 3.56}
      - {species.R_d: 2.5, species.R_rho: 4.48}
      - {species.R_d: 2.5, species.R_rho: 5}
      # R_d = 2.75
      - {species.R_d: 2.75, species.R_rho: 3.02}
      - {species.R_d: 2.75, species.R_rho: 3.88}
      - {species.R_d: 2.75, species.R_rho: 4.66}
      - {species.R_d: 2.75, species.R_rho: 5}
      # R_d = 3
      - {species.R_d: 3, species.R_rho: 3.27}
      - {species.R_d: 3, species.R_rho: 4.2}
      - {species.R_d: 3, species.R_rho: 4.83}
      - {species.R_d: 3, species.R_rho: 5}
    snapshots:
      - {species.R_d: 1.5, species.R_rho: 2.8}
