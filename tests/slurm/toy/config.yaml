# The toy grid: one case per gravity (m/s^2). Its summary has the same shape as a
# project grid's results/<grid>/summary.csv: one row per case id.
grid: toy
cases:
  earth: {gravity: 9.81}
  mars: {gravity: 3.71}
  moon: {gravity: 1.62}
