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
