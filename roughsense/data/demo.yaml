# Calibration of the simulated Leo Rover used by `roughsense demo` (overrides of the defaults).
# Chosen like the paper does it, before the experiments and not from the evaluated runs:
#   roughness.pc_max: RMSE of a barely traversable cell for a 0.065 m wheel (a ~10 cm rock in a
#     0.25 m cell gives about 3 cm);
#   imu.imu_max: V_imu_hat of the simulated rover driving at 0.3 m/s over such ground.
roughness:
  pc_max: 0.03
imu:
  imu_max: 10.0
