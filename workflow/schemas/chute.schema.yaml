$schema: "https://json-schema.org/draft/2020-12/schema"
$id: "granmix/chute.schema.yaml"
title: granmix calibration chute
description: >
  A periodic inclined chute for calibrating C_1 and C_2 (physics brief section 7): a
  bed of a uniform bidisperse mixture on a rough base of frozen particles, between two
  side plates, periodic along the flow, driven by gravity tilted by the chute angle.
  No feed, no end walls, no mesh. Coordinates are those of the tilted frame: x down
  the chute (periodic), y across the gap, z normal to the base. Lengths of the box are
  given in large-particle diameters d_l so that one scene scales over R_d; everything
  else is SI. Every field has a default; checks that involve several fields are made by
  granmix.scenes.chute after this schema.
type: object
additionalProperties: false
properties:
  name:
    type: string
    description: A label for the scene; not used in any computation.
    default: chute
    pattern: "^[A-Za-z0-9_.-]+$"
  species:
    type: object
    additionalProperties: false
    description: The two particle species; l is the larger, s the smaller (monodisperse each).
    default: {}
    properties:
      d_s:
        type: number
        description: Diameter of the small particles d_s, m.
        exclusiveMinimum: 0
        maximum: 0.1
        default: 0.002
      rho_s:
        type: number
        description: Material density of the small particles rho_s, kg/m^3.
        exclusiveMinimum: 0
        maximum: 25000
        default: 1000
      R_d:
        type: number
        description: Size ratio R_d = d_l / d_s, from 1 to 3 (the range the stability battery covered).
        minimum: 1
        maximum: 3
        default: 1.5
      R_rho:
        type: number
        description: Density ratio R_rho = rho_l / rho_s, from 0.1 to 10 (above 1 large particles are heavy).
        minimum: 0.1
        maximum: 10
        default: 1.0
  mixture:
    type: object
    additionalProperties: false
    description: The uniform mixture the bed starts from.
    default: {}
    properties:
      c_l:
        type: number
        description: Volume fraction of large particles among the solids of the bed, strictly between 0 and 1 (a calibration needs both species).
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.5
  geometry:
    type: object
    additionalProperties: false
    description: The chute box, in large-particle diameters d_l.
    default: {}
    properties:
      length:
        type: number
        description: Periodic length along the flow, in d_l (rounded down to a whole number of base particles).
        minimum: 4
        maximum: 200
        default: 16
      gap:
        type: number
        description: Gap between the two side plates, in d_l; at least 2 so large particles pass each other.
        minimum: 2
        maximum: 50
        default: 4
      depth:
        type: number
        description: >
          Bed thickness above the base, in d_l, counted as solid volume / (length x gap x
          packing_fraction); the flowing bed is somewhat thicker because it dilates.
        minimum: 3
        maximum: 100
        default: 8
      angle:
        type: number
        description: Chute inclination, degrees; gravity is tilted by it in the x-z plane.
        exclusiveMinimum: 0
        maximum: 60
        default: 34
      base_diameter:
        type: number
        description: >
          Diameter of the frozen base particles, in d_s. They sit on a square lattice of
          that spacing; at most 1 so that no particle fits through the base.
        minimum: 0.5
        maximum: 1
        default: 1
  packing:
    type: object
    additionalProperties: false
    description: How the initial bed is made.
    default: {}
    properties:
      packing_fraction:
        type: number
        description: Solid fraction of the settled bed, used to turn depth into an amount of solid.
        minimum: 0.4
        maximum: 0.7
        default: 0.58
      insert_fraction:
        type: number
        description: >
          Solid fraction of the loose random packing created at the start (fix
          insert/pack with an overlap check) from which the bed settles.
        minimum: 0.05
        maximum: 0.35
        default: 0.2
  contacts:
    type: object
    additionalProperties: false
    description: Linear spring-dashpot (LIGGGHTS hooke/stiffness) contacts, the same for all pairs; as in the heap scene.
    default: {}
    properties:
      t_c:
        type: number
        description: Binary collision time t_c, s.
        exclusiveMinimum: 0
        maximum: 0.1
        default: 0.0005
      restitution:
        type: number
        description: Normal restitution coefficient e, in (0, 1].
        exclusiveMinimum: 0
        maximum: 1
        default: 0.2
      friction:
        type: number
        description: Particle-particle Coulomb friction coefficient.
        minimum: 0
        maximum: 2
        default: 0.5
      friction_wall:
        type: number
        description: Coulomb friction coefficient against the side plates and the frozen base particles.
        minimum: 0
        maximum: 2
        default: 0.5
      kt_over_kn:
        type: number
        description: Ratio of tangential to normal spring stiffness k_t / k_n.
        exclusiveMinimum: 0
        maximum: 1
        default: 0.2857142857142857
      restitution_target:
        type: string
        enum: [nominal, delivered]
        x-granmix-optional: true
        description: >
          What contacts.restitution means: nominal (the constants of a continuous-time
          collision with that e; the default, also when the field is absent) or
          delivered (the constants that deliver it on average over contact phases at
          the scene's N = t_c / dt); see the heap scene schema. Optional, so that the
          chute cases of the shipped calibrations keep their ids.
      tangential_damping:
        type: number
        x-granmix-optional: true
        description: >
          Tangential damping constant over the normal one, gamma_t / gamma_n
          (dimensionless). 1 is LIGGGHTS' own hooke choice and granmix's default (also when the
          field is absent: optional, so that the shipped calibrations' chute cases keep
          their ids); it overdamps a sticking contact: the tangential oscillation,
          on the reduced mass 2/7 m_eff, is damped 3.5 times as strongly as the normal one,
          past critical at e = 0.2. 0 switches tangential damping off. The source study
          does not state it.
        minimum: 0
        maximum: 2
      limit_force:
        type: boolean
        x-granmix-optional: true
        description: >
          Clip the normal force at zero so that it never pulls (LIGGGHTS limitForce on);
          by default (also when absent) a dashpot pulls briefly at the end of a strongly damped contact.
      rolling_friction:
        type: number
        x-granmix-optional: true
        description: >
          Coefficient of rolling friction (LIGGGHTS rolling_friction epsd2; dimensionless),
          0 = none (also when absent), as for ideal spheres. A small value stands for the asphericity of
          real grains.
        minimum: 0
        maximum: 0.5
  run:
    type: object
    additionalProperties: false
    description: Time integration, output and restart.
    default: {}
    properties:
      duration:
        type: number
        description: Simulated time, s.
        exclusiveMinimum: 0
        maximum: 1000
        default: 2.5
      steps_per_collision:
        type: integer
        description: N = t_c / dt, the number of time steps per binary collision.
        minimum: 1
        maximum: 1000
        default: 20
      seed:
        type: integer
        description: Random seed of the initial packing (granmix maps it to the primes LIGGGHTS wants).
        minimum: 0
        maximum: 1000000
        default: 1
      dump_interval:
        type: number
        description: Simulated time between two particle dumps, s.
        exclusiveMinimum: 0
        default: 0.02
      restart_interval:
        type: number
        description: Simulated time between two restart files, s.
        exclusiveMinimum: 0
        default: 1
      thermo_interval:
        type: number
        description: Simulated time between two thermo lines (progress, NaN and lost-particle checks), s.
        exclusiveMinimum: 0
        default: 0.02
  outputs:
    type: object
    additionalProperties: false
    description: What the run writes besides restart files.
    default: {}
    properties:
      compress_dumps:
        type: boolean
        description: Gzip the dump files after the run (dump.*.liggghts.gz).
        default: false
