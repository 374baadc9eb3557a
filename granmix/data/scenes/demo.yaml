# A scaled-down heap that runs in about a minute on one core: a quarter of the
# source study's width and two thirds of its gap, the same particles, contacts and
# feed rate per unit gap.
name: demo
geometry:
  width: 0.1
  gap: 0.01
run:
  duration: 2.5
  dump_interval: 0.1
  restart_interval: 1
  thermo_interval: 0.02
