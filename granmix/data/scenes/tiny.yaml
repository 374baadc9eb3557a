# The smallest heap that still forms a deposit along its whole length; for tests.
name: tiny
geometry:
  width: 0.06
  gap: 0.007
  feed_length: 0.012
run:
  duration: 0.6
  dump_interval: 0.1
  restart_interval: 0.2
  thermo_interval: 0.01
