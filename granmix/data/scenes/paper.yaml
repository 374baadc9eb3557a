# The source study's bounded heap (physics brief section 4): 40 cm wide, 1.5 cm gap,
# bottom at 28 degrees, feed q = 20 cm^2/s, d_s = 2 mm, t_c = 0.5 ms, e = 0.2, mu = 0.5.
name: paper
geometry:
  width: 0.4
  gap: 0.015
  bottom_angle: 28
run:
  duration: 40
  dump_interval: 0.5
  restart_interval: 2
  thermo_interval: 0.1
  # The buried deposit is retired (docs/cost.md): every 1 s, deposited particles more than
  # 4 large diameters below the flowing layer leave the simulation, those between 2 and 4
  # are held. Side by side with the plain heap at R_d 1.5, c_l 0.1, R_rho 1 and 3, 16 s,
  # same seed: the same xbar_l, depth and surface speed, the deposit's mass exact, about
  # 2x less CPU at 16 s and 3x to 4x projected at 40 s. retire: {interval: null} turns it off.
  retire: {interval: 1, depth: 4, skin: 2}
