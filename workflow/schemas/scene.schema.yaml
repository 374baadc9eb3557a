$schema: "https://json-schema.org/draft/2020-12/schema"
$id: "granmix/scene.schema.yaml"
title: granmix scene
description: >
  One quasi-2D bounded-heap DEM scene (physics brief section 4). SI units throughout.
  Every field has a default (the source study's value where it has one); a scene file
  names only what it changes. Checks that involve several fields (gap against particle
  size, feed region against feed rate, time step against the safety limit) are made by
  granmix.scenes.layering after this schema.
type: object
additionalProperties: false
properties:
  name:
    type: string
    description: A label for the scene; not used in any computation.
    default: scene
    pattern: "^[A-Za-z0-9_.-]+$"
  preset:
    type: string
    description: >
      Name of a built-in scene (paper, demo, tiny) this file starts from; the fields of
      the file override the preset's.
    enum: [paper, demo, tiny]
  geometry:
    type: object
    additionalProperties: false
    description: The heap box. x streamwise from the feed wall, y across the gap, z up.
    default: {}
    properties:
      width:
        type: number
        description: Heap width W between feed wall and end wall, m.
        exclusiveMinimum: 0
        maximum: 10
        default: 0.4
      gap:
        type: number
        description: Gap T between the two side plates, m. Must hold the large particles.
        exclusiveMinimum: 0
        maximum: 1
        default: 0.015
      bottom_angle:
        type: number
        description: Inclination of the bottom plane to the horizontal, degrees; high at the feed end.
        minimum: 0
        maximum: 60
        default: 28
      feed_length:
        type: number
        description: Streamwise length of the feed insertion region next to the feed wall, m.
        exclusiveMinimum: 0
        default: 0.02
      height:
        type:
          - number
          - "null"
        description: >
          Height of the simulation box above the lowest point of the bottom, m. null derives
          it from the feed rate, the duration and the bottom so that the heap never reaches
          the feed region.
        exclusiveMinimum: 0
        default: null
  species:
    type: object
    additionalProperties: false
    description: The two particle species; l is the larger, s the smaller.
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
        description: >
          Size ratio R_d = d_l / d_s, from 1 to 3 (the range the stability battery,
          docs/stability.md, has measured).
        minimum: 1
        maximum: 3
        default: 1.5
      R_rho:
        type: number
        description: >
          Density ratio R_rho = rho_l / rho_s (above 1 large particles are heavy), from 0.1
          to 10 (the range the stability battery, docs/stability.md, has measured).
        minimum: 0.1
        maximum: 10
        default: 1.0
      size_spread:
        type: number
        description: >
          Relative half-width of a uniform spread of diameters within each species
          (0 = monodisperse); each species is drawn as 5 discrete sizes d (1 + s k / 2),
          k = -2..2 (from d (1 - s) to d (1 + s)), with equal volume shares.
        minimum: 0
        maximum: 0.2
        default: 0.0
  feed:
    type: object
    additionalProperties: false
    description: The well-mixed feed stream entering at the high end.
    default: {}
    properties:
      c_l:
        type: number
        description: Volume fraction of large particles among the fed solids, 0 to 1.
        minimum: 0
        maximum: 1
        default: 0.1
      q:
        type: number
        description: >
          2D volumetric feed rate per unit gap width, m^2/s (bulk volume of the deposited
          heap per unit time and per unit gap).
        exclusiveMinimum: 0
        maximum: 0.1
        default: 0.002
      packing_fraction:
        type: number
        description: >
          Solid volume fraction of the deposited heap, used to turn q into a particle
          volume rate phi q T. The default 0.6 is that of a randomly packed heap of
          frictional spheres (between random loose packing 0.55 and random close packing 0.64).
        exclusiveMinimum: 0.3
        maximum: 0.74
        default: 0.6
      inlet_speed:
        type: number
        description: Downward speed given to particles at insertion, m/s.
        minimum: 0
        maximum: 10
        default: 0.5
      insert_interval:
        type: number
        description: Time between two insertion events, s.
        exclusiveMinimum: 0
        maximum: 1
        default: 0.02
      drop_height:
        type: number
        description: >
          Height of the feed region's lower face above the highest expected heap surface
          at the feed wall, m. That surface is the bottom at the feed wall raised by the
          mean rise of the deposit, q t / W, plus the rise of a surface 7 degrees steeper
          than the bottom over the heap width; the feed region rises with it (in steps of
          feed.rise_step), so the drop does not change as the heap grows and does not
          depend on run.duration. The source study does not state its drop height.
        exclusiveMinimum: 0
        maximum: 2
        default: 0.03
      rise_step:
        type: number
        description: >
          How far the feed region rises at a time, m (LIGGGHTS does not insert into a
          moving region, so the feed is re-placed each time the expected surface has
          risen this much: every rise_step W / q seconds, rounded to whole insertion
          intervals). The drop height varies by this much within a step.
        exclusiveMinimum: 0
        maximum: 0.1
        default: 0.002
  contacts:
    type: object
    additionalProperties: false
    description: Linear spring-dashpot (LIGGGHTS hooke/stiffness) contacts, the same for all pairs.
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
        description: Particle-wall Coulomb friction coefficient (side plates, end walls, bottom).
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
        description: >
          What contacts.restitution means. nominal: the spring-dashpot constants are
          those of a continuous-time collision with restitution e; stepped at
          dt = t_c / N the engine delivers less (8 % less on average over contact
          phases at N = 20 and e = 0.2, 19 % at the worst phase). delivered: the
          constants are built from the input restitution that delivers e on average at
          the scene's N (scene.json derived.contact_delivery gives both).
        default: nominal
      tangential_damping:
        type: number
        description: >
          Tangential damping constant over the normal one, gamma_t / gamma_n
          (dimensionless). 1 is LIGGGHTS' own hooke choice and granmix's default; it overdamps a sticking contact: the tangential oscillation,
          on the reduced mass 2/7 m_eff, is damped 3.5 times as strongly as the normal one,
          past critical at e = 0.2. 0 switches tangential damping off. The source study
          does not state it.
        minimum: 0
        maximum: 2
        default: 1.0
      limit_force:
        type: boolean
        description: >
          Clip the normal force at zero so that it never pulls (LIGGGHTS limitForce on);
          by default a dashpot pulls briefly at the end of a strongly damped contact.
        default: false
      rolling_friction:
        type: number
        description: >
          Coefficient of rolling friction (LIGGGHTS rolling_friction epsd2; dimensionless),
          0 = none, as for ideal spheres. A small value stands for the asphericity of
          real grains.
        minimum: 0
        maximum: 0.5
        default: 0.0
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
        default: 40
      steps_per_collision:
        type: integer
        description: N = t_c / dt, the number of time steps per binary collision.
        minimum: 1
        maximum: 1000
        default: 20
      seed:
        type: integer
        description: Random seed of the insertion (any non-negative integer; granmix maps it to the primes LIGGGHTS wants).
        minimum: 0
        maximum: 1000000
        default: 1
      dump_interval:
        type: number
        description: Simulated time between two particle dumps, s.
        exclusiveMinimum: 0
        default: 0.5
      restart_interval:
        type: number
        description: Simulated time between two restart files, s.
        exclusiveMinimum: 0
        default: 5
      thermo_interval:
        type: number
        description: Simulated time between two thermo lines (progress, NaN and lost-particle checks), s.
        exclusiveMinimum: 0
        default: 0.05
      stop_when:
        type: object
        x-granmix-optional: true
        additionalProperties: false
        description: >
          Let the run stop itself once its answer is known (docs/cost.md): every
          `check_interval` of simulated time the deposit laid down so far is analysed, and
          the run stops when its class is decided at `z` standard errors (|offset| - z se >
          0.015 for rising or sinking, |offset| + z se <= 0.015 for mixed) at `confirm`
          checks in a row, or its standard error is at most `se`; run.duration is the most
          it runs, and a run that reaches it undecided says so. No decision is taken before
          the analysis finds a steady deposit. The uncertainty used is the analysis'
          jackknife error with `se_floor` added in quadrature: the offset wanders slowly,
          and a rule that trusts the jackknife alone decides wrongly far more often than
          z suggests (bench/stopping.py).
        properties:
          check_interval:
            type: number
            description: Simulated time between two checks, s; a multiple of run.dump_interval.
            exclusiveMinimum: 0
            default: 2
          z:
            type: number
            description: Standard errors a class needs (dimensionless).
            exclusiveMinimum: 0
            maximum: 10
            default: 2
          se:
            type: ["number", "null"]
            description: Stop once the standard error of xbar_l is at most this (dimensionless); null for no such target.
            exclusiveMinimum: 0
            default: null
          se_floor:
            type: number
            description: >
              Added in quadrature to the analysis' standard error before any decision
              (dimensionless): the floor near 0.01 that the demo heap's error stops at
              (docs/accuracy.md).
            minimum: 0
            maximum: 1
            default: 0.01
          confirm:
            type: integer
            description: Checks in a row that must reach the same decision.
            minimum: 1
            maximum: 10
            default: 2
      retire:
        type: object
        x-granmix-optional: true
        additionalProperties: false
        description: >
          Retire the buried deposit (docs/cost.md): every `interval` of simulated time the
          run stops, the particles that are deposited (slow since their deposition, by the
          analysis' criterion) and deeper than `depth` large diameters below the local bottom
          of the flowing layer are written to control/retired.<step>.csv and removed from the simulation, and
          the deposited particles between `skin` and `depth` large diameters below it are
          held fixed (fix freeze), so the flowing layer still runs over a granular bed. The
          analysis merges the retired particles back into the deposit. Off when the block is
          absent or its interval is null.
        properties:
          interval:
            type: ["number", "null"]
            description: >
              Simulated time between two retirements, s; a multiple of run.dump_interval
              (a retirement reads the dump written at its step). null: no retirement.
            exclusiveMinimum: 0
            default: null
          depth:
            type: number
            description: Depth below the flowing layer's bottom beyond which deposited particles are retired, in large diameters.
            minimum: 1
            maximum: 100
            default: 6
          skin:
            type: number
            description: >
              Depth below the flowing layer's bottom beyond which deposited particles are held
              fixed until they are retired, in large diameters (at most `depth`).
            minimum: 0
            maximum: 100
            default: 3
  outputs:
    type: object
    additionalProperties: false
    description: What the run writes besides restart files.
    default: {}
    properties:
      compress_dumps:
        type: boolean
        description: >
          Gzip the dump files (dump.*.liggghts.gz) once the run has finished. The Debian
          LIGGGHTS build cannot write gzipped dumps itself, so granmix compresses them
          after the run; the dump reader reads both forms.
        default: false
