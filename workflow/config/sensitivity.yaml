# The chute screen of docs/fidelity.md: nine modelling choices the source study leaves
# unstated (physics brief section 9), each at granmix's default (low) and one
# alternative (high), in a 16-row two-level design, at (R_d, R_rho) = (1.5, 2) and
# (1.5, 3), initial bed c_l = 0.1, two seeds: 64 chute runs.
#
#   granmix sensitivity plan workflow/config/sensitivity.yaml
#   snakemake sensitivity --configfile workflow/config/sensitivity.yaml --cores 2
#   granmix sensitivity report workflow/config/sensitivity.yaml -w results/sensitivity/chute-screen/runs -o docs/fidelity
screen:
  name: chute-screen
  c_l: 0.1
  points:
    - [1.5, 2.0]
    - [1.5, 3.0]
  repeats: 2
  runs: 16
  factors:
    tangential_damping:   # gamma_t = gamma_n (LIGGGHTS' hooke choice) against none
      field: contacts.tangential_damping
      low: 1.0
      high: 0.0
    kt_over_kn:
      field: contacts.kt_over_kn
      low: 0.2857142857142857
      high: 1.0
    limit_force:          # may the normal force pull at the end of a contact?
      field: contacts.limit_force
      low: false
      high: true
    restitution:          # the constants of e, or those that deliver e at N
      field: contacts.restitution_target
      low: nominal
      high: delivered
    steps_per_collision:
      field: run.steps_per_collision
      low: 20
      high: 50
    wall_friction:
      field: contacts.friction_wall
      low: 0.5
      high: 0.25
    rolling_friction:     # none (ideal spheres) against a small epsd2 coefficient
      field: contacts.rolling_friction
      low: 0.0
      high: 0.02
    gap:                  # the chute's gap, in large diameters
      field: geometry.gap
      low: 4
      high: 6
    angle:                # the chute's inclination, degrees
      field: geometry.angle
      low: 34
      high: 30
