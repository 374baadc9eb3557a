# Which unstated contact choices set the heap's surface angle (docs/fidelity.md, "A lead: the
# heap's surface angle"). In the 40 cm heap at R_rho = 2 the deposit leans more to rising the
# steeper the heap runs: 28.7, 30.8 and 32.3 degrees gave xbar_l 0.535, 0.591 and 0.629 (side-wall
# friction 0.25, the baseline, rolling friction 0.02), and the study's 28 degree bottom is "close
# to the angle of repose". A 40 cm run costs 1.5 core-hours, so the angle is screened here in
# the source study's heap cut to 10 cm (its 1.5 cm gap, bottom angle, particles and feed rate),
# filled for 4 s, one factor changed per series. The first three series repeat the 40 cm
# levels, so the small heap's angles can be checked against the large heap's before the
# others are read. Two series come after the one-factor ones: the baseline with another seed
# (the angle's own scatter) and the two tangential choices together (whether their shifts add).
#
#   granmix cases workflow/config/angle-screen.yaml --plan
#   snakemake --configfile workflow/config/angle-screen.yaml --cores 2
#   granmix sensitivity heap40 workflow/config/angle-screen.yaml -o docs/fidelity/angles.csv
grid: angle-screen
description: The heap's surface angle against each unstated contact choice, R_d 1.5, R_rho 2, feed c_l 0.1, 10 cm.
scene: paper
ranks: 1
mpi: mpiexec --bind-to none
coefficients: granmix-deposit-v2
overrides:
  geometry: {width: 0.1}
  run: {duration: 4}
  feed: {c_l: 0.1}
  species: {R_d: 1.5, R_rho: 2}
series:
  - name: baseline
    points: [{species.R_rho: 2}]
  - name: wall-0.25
    overrides: {contacts: {friction_wall: 0.25}}
    points: [{species.R_rho: 2}]
  - name: rolling-0.02
    overrides: {contacts: {rolling_friction: 0.02}}
    points: [{species.R_rho: 2}]
  - name: wall-0
    overrides: {contacts: {friction_wall: 0.0}}
    points: [{species.R_rho: 2}]
  - name: no-tangential-damping
    overrides: {contacts: {tangential_damping: 0.0}}
    points: [{species.R_rho: 2}]
  - name: kt-1
    overrides: {contacts: {kt_over_kn: 1.0}}
    points: [{species.R_rho: 2}]
  - name: limit-force
    overrides: {contacts: {limit_force: true}}
    points: [{species.R_rho: 2}]
  - name: restitution-delivered
    overrides: {contacts: {restitution_target: delivered}}
    points: [{species.R_rho: 2}]
  - name: steps-50
    overrides: {run: {steps_per_collision: 50}}
    points: [{species.R_rho: 2}]
  - name: seed-2
    overrides: {run: {seed: 2}}
    points: [{species.R_rho: 2}]
  - name: tangential-both
    overrides: {contacts: {tangential_damping: 0.0, kt_over_kn: 1.0}}
    points: [{species.R_rho: 2}]
