# BorealTC (norlab-ulaval/BorealTC; Clearpath Husky A200): imu_XX.csv + pro_XX.csv, see
# ../shared/data/borealtc/README.md.
#   roughsense imu IMU/imu_00.csv --speed IMU/pro_00.csv --config configs/borealtc.yaml
imu:
  sample_rate: 100.0      # BorealTC IMU logs are a uniform 100 Hz
  gravity: highpass       # the wheel speeds vary within a run: with gravity kept, the window std of
                          # |g|/v measures the speed changes, not the terrain (ASPHALT: 14.5 of 17 1/s)
  # No notch band. The 27.5 Hz default is the Leo Rover's motor line; the Husky's own lines are
  # unknown and BorealTC has no stationary (wheels-in-the-air) recording for `roughsense spectrum`.
  # Used on each run, the finder sees no line 10 dB above its +-5 Hz surroundings; at 6 dB it finds
  # a few weak ones (2-29 Hz), none common to all six runs: no evidence of a rover line to remove.
  notch_bands: []
  imu_max: 40.0           # `roughsense imu` proposal (99th percentile of V_imu_hat while moving) on the
                          # run with the strongest raw vibration, SNOW/imu_00 (38.8 1/s, gravity: highpass)
imu_csv:
  time_column: time
  time_unit: s
  accel_columns: [ax, ay, az]   # m/s^2, gravity on +z (about 9.8)
  accel_unit: m/s^2
  speed_time_column: time
  speed_time_unit: s
  speed_columns: [velL, velR]   # wheel speeds [m/s], signed; speed = mean of |velL|, |velR|
