# Joint-6 model of the ABB IRB 140 (thesis eq. 3.11):
#   q6'' = -k1 sign(q6') - k2 q6' - k3 g sin(q6) - k4 g cos(q6) + ku u
# Values: thesis Table 3.2 ("guesstimated" parameters used to simulate the robot).
# Units: k1 [rad/s^2], k2 [1/s], k3 and k4 [1/m] (k3 g is an acceleration), ku [rad/(N m s^2)] = 1/J6,
# g [m/s^2]. Physical reading with J6 = 1/ku = 1.70 kg m^2: Coulomb torque 0.150 N m, viscous 2.27 N m s,
# gravity moment m6 lmx6 = 4.84 kg m (about 47.5 N m peak at g = 9.81).
k1: 0.0880
k2: 1.3376
k3: 2.8495
k4: 0.0032
ku: 0.5884
g: 9.81
