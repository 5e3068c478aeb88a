# RoughSense configuration. Every key, its unit and meaning; values are the paper's defaults.
# A config file needs only the keys it changes. Unknown keys are an error.

grid:  # Grid geometry and the point selection for each cell.
  resolution: 0.25  # [m] edge length of a square grid cell
  window: 5.0  # [m] edge of the local prediction window centred on the rover
  height_cut: 1.0  # [m] ignore points higher than this above the rover (whole-map mode: above the cell's lowest point)
  min_points: 10  # [points] a cell with fewer points gets no value of its own (unknown)
  fill_from_coarse: true  # [-] give sparse cells the value of the coarser cell they lie in, flagged
  coarse_factor: 4  # [cells] edge of the coarser fill cell, in fine cells (at most 16)
  frame: map  # [-] frame id of the map the cells live in

roughness:  # Per-cell RANSAC plane fit and the point-cloud vibration proxy V_pc.
  engine: batched  # [-] plane-fit engine: 'batched' (fast, compiled) or 'open3d' (segment_plane reference) (one of: batched, open3d)
  iterations: 100  # [hypotheses] RANSAC iterations (plane hypotheses) per cell
  inlier_threshold: 0.05  # [m] max point-to-plane distance of a RANSAC inlier
  score_points: 64  # [points] batched engine: points of a cell used to score each hypothesis (all if fewer)
  refine: true  # [-] refit the best plane by least squares on its inliers before the RMSE
  pc_max: 0.05  # [m] RMSE that maps to V_pc = 1 (fixed min-max normalisation, min = 0)
  seed: 0  # [-] seed of the RANSAC sampling (per cell, independent of computation order)
  threads: 1  # [threads] batched engine, whole-map passes: threads (0 = every core); results are bit-identical for any number

imu:  # Proprioceptive observation V_imu from linear acceleration.
  sample_rate: 200.0  # [Hz] nominal IMU sample rate
  notch_bands: [[27.5, 5.0]]  # [Hz] rover-induced bands removed before the norm: [[centre, width], ...]
  notch_order: 2  # [-] Butterworth band-stop order per band (second-order sections)
  window: 100  # [samples] sliding window k of the standard deviation
  speed_eps: 0.05  # [m/s] floor epsilon of the speed in the speed normalisation
  standstill_speed: 0.05  # [m/s] below this speed the rover stands still: N, V_imu_hat and V_imu are undefined (NaN) and the sample does not enter the window (0 = the paper's max(|v|, eps) at every speed)
  imu_max: 5.0  # [1/s] V_imu_hat that maps to V_imu = 1 ((m/s^2)/(m/s))
  rate_tolerance: 0.1  # [-] a measured rate deviating from sample_rate by more than this fraction is rejected (the notch bands would land on the wrong frequencies; usually a wrong sample_rate or imu_csv.time_unit)
  max_gap: 0.1  # [s] a step between stamps longer than this is a gap (filter state is reset)
  gravity: keep  # [-] 'keep': norm of the filtered acceleration as measured, gravity included (the paper's input; the window std removes the constant |g| only while the speed is constant, as with the paper's constant speed commands: a varying speed makes |g|/v vary and the score measure speed changes); 'highpass': remove gravity and slow tilt per axis with a causal Butterworth high-pass at highpass_hz before the norm (use it when the speed varies, e.g. wheel odometry) (one of: keep, highpass)
  highpass_hz: 0.5  # [Hz] corner of the per-axis high-pass used when gravity = 'highpass'
  highpass_order: 2  # [-] Butterworth order of that high-pass
  imu_max_percentile: 99.0  # [%] percentile of V_imu_hat (samples taken while moving) proposed as imu_max by the calibration helper
  spectrum_segment: 2.0  # [s] Welch segment length of the resonance finder (resolution 1/segment Hz)
  spectrum_prominence: 10.0  # [dB] a spectral peak must stand this far above its surroundings (scipy find_peaks prominence)
  spectrum_tolerance: 1.0  # [Hz] peaks of the stationary and moving spectra closer than this are the same (rover-induced) line
  spectrum_min_width: 5.0  # [Hz] narrowest notch band written for a found line (the paper's 5 Hz); wider if the line is wider
  spectrum_fmin: 2.0  # [Hz] peaks below this are ignored (body motion and driving dynamics, not a resonance to notch)

imu_csv:  # Column names and units of IMU / speed CSV files.
  time_column: time  # [-] IMU CSV column holding the time stamp
  time_unit: s  # [-] unit of the time column (one of: s, ms, us, ns)
  accel_columns: [ax, ay, az]  # [-] IMU CSV columns of linear acceleration x, y, z
  accel_unit: m/s^2  # [-] unit of the acceleration columns (one of: m/s^2, g)
  speed_time_column: time  # [-] speed CSV column holding the time stamp
  speed_time_unit: s  # [-] unit of the speed CSV time column (one of: s, ms, us, ns)
  speed_columns: [v]  # [-] speed CSV column(s); several are averaged in absolute value (wheels)

rls:  # Online correction V_corrected = alpha * V_pc + beta by recursive least squares.
  forgetting: 0.995  # [-] forgetting factor lambda
  theta0: [1.0, 0.0]  # [-] initial [alpha, beta] (identity mapping)
  p0: 10.0  # [-] initial covariance P = p0 * I
  denom_floor: 1.0e-06  # [-] floor of the gain denominator lambda + x^T P x
  gate: 0.5  # [score] skip an update whose |V_imu - x^T theta| exceeds this (residual gating)
  gate_sigmas: 4.0  # [sigma] innovation gate: also skip only beyond this many expected residual std (0: fixed gate)
  gate_sigma0: 0.1  # [score] residual std assumed before any observation (innovation gate)
  gate_patience: 10  # [updates] after this many consecutive gated residuals the change is taken as real: P is reset to p0 * I and the update is accepted (0 disables gating)
  alpha_bounds: [0.0, 5.0]  # [-] alpha is clipped to [low, high]
  beta_bounds: [-1.0, 1.0]  # [-] beta is clipped to [low, high]
  inflation: 1.0e-06  # [-] added to the diagonal of P when it stops being symmetric positive definite (P is reset to p0 * I if that does not restore it)
  p_max: 1000000.0  # [-] P is reset to p0 * I when its trace exceeds this (covariance wind-up under poor excitation)
  clip_output: true  # [-] clip the corrected score alpha * V_pc + beta to the score range [0, 1]

bag:  # Topics and frames read from a bag (the paper's defaults).
  imu_topic: /livox/imu  # [-] sensor_msgs/Imu topic
  cloud_topic: /cloud_map  # [-] sensor_msgs/PointCloud2 topic: accumulated SLAM map or raw scans (cloud_kind)
  pose_source: tf  # [-] where the rover pose comes from (one of: tf, odom)
  tf_topic: /tf  # [-] tf2_msgs/TFMessage topic
  odom_topic: /odom  # [-] nav_msgs/Odometry topic (pose if pose_source=odom; speed if speed_source=odom)
  speed_source: cmd_vel  # [-] where the speed comes from: cmd_vel, the odometry twist, or wheel joint velocities x wheel_radius (one of: cmd_vel, odom, joint_states)
  cmd_vel_topic: /cmd_vel  # [-] geometry_msgs/Twist (or TwistStamped) topic
  joint_states_topic: /joint_states  # [-] sensor_msgs/JointState topic (speed if speed_source=joint_states)
  wheel_joints: []  # [-] joints whose mean |velocity| is the wheel speed ([]: every joint with 'wheel' in its name)
  wheel_radius: 0.065  # [m] wheel radius: joint velocity [rad/s] x radius = speed (Leo Rover; Husky 0.165)
  auto_topics: true  # [-] a configured topic missing from the bag is replaced by the bag's only topic of the needed type (and said so); speed and pose sources fall back the same way
  cloud_kind: auto  # [-] the cloud topic holds an accumulated map (used as it is) or raw scans (accumulated here with the pose at each scan's stamp); auto: scans when the cloud's frame moves with the rover (not the map frame nor an ancestor of the base frame) (one of: auto, map, scans)
  scan_voxel: 0.1  # [m] edge of the voxels scans are accumulated into
  scan_points_per_voxel: 10  # [points] raw points kept per voxel (later points of a full voxel are dropped)
  scan_extent: 20.0  # [m] accumulated points farther than this (horizontally) from the latest scan origin are dropped
  scan_range: [0.5, 100.0]  # [m] scan points closer or farther than [min, max] from the sensor are dropped
  scan_publish_period: 1.0  # [s] the accumulated scans are handed to the estimator this often (scan time)
  deskew: true  # [-] move each scan point with the pose at its own time when the scan has a per-point time field (Ouster t, Velodyne time, Livox timestamp / offset_time, Hesai timestamp)
  tf_buffer: 10.0  # [s] TF history kept per edge for the interpolated lookups of scans
  map_frame: map  # [-] fixed frame of the map and the poses
  base_frame: base_footprint  # [-] rover body frame
  tf_static_topic: /tf_static  # [-] tf2_msgs/TFMessage topic of static transforms (optional)
  stamp_source: header  # [-] time of a record: 'header' (message stamp; bag time if the stamp is zero or the message has no header) or 'bag' (receive time of every message) (one of: header, bag)
  reorder_window: 0.5  # [s] records are sorted by stamp within this window across topics; a record later than that is dropped (a late cloud is re-stamped instead) and reported
  max_time_jump: 1.0  # [s] a forward step between stamps of the IMU or pose stream longer than this is reported as a time jump
  max_pose_gap: 0.5  # [s] no pose for longer than this is reported as a pose gap
  skip_superseded_clouds: true  # [-] replay: a map cloud replaced by a newer one before the next pose is not passed on (it could not be used; the results are the same), the first cloud always is
  max_extent: 1000.0  # [m] cloud points farther than this (x, y) from the median of their cloud are dropped and reported (a far or bit-flipped coordinate would make the grid follow the bounding box); 0 keeps all

estimator:  # When an update runs and what it observes.
  hysteresis: 0.05  # [m] the rover must be this far inside a new cell before it counts as entered
  min_samples: 20  # [samples] a cell is observed only from at least this many IMU samples taken while moving
  min_speed: 0.02  # [m/s] samples taken slower than this are not used for observation
  log_radius: 12  # [cells] predictions of cells up to this many cells away are logged at each update

correction:  # Which correction is published as V_corrected, and the parts of the RoughSense model.
  model: roughsense  # [-] published correction: pc (V_pc alone), paper (alpha V_pc + beta), footprint, regression, kriging, full, or roughsense (self-checked choice among all of them) (one of: pc, paper, footprint, regression, kriging, full, roughsense)
  footprint: true  # [-] footprint part: V_pc aggregated under the rover's wheels
  wheelbase: 0.3  # [m] distance between front and rear wheel axles (Leo Rover)
  track: 0.36  # [m] distance between left and right wheels (Leo Rover)
  regression: true  # [-] regression part: RLS on several regressors
  regressors: [v_pc, fp_mean, fp_max]  # [-] regressors of the regression part (plus an intercept): v_pc, fp_mean, fp_max, slope, speed
  coef_bounds: [-5.0, 5.0]  # [-] regression coefficients are clipped to [low, high]
  forgetting: 0.995  # [-] forgetting factor of the footprint and regression RLS
  robust: huber  # [-] outliers in the footprint and regression RLS: gate (skip, like the paper's RLS), huber (clip the residual at huber * expected std) or none (one of: gate, huber, none)
  huber: 0.5  # [sigma] residual clip of robust: huber, in expected residual std (0.5: close to least absolute deviations, which fit the median error the evaluation scores)
  kriging: true  # [-] spatial part: residuals of observed cells kriged to nearby cells
  kriging_points: 48  # [cells] at most this many observed cells (nearest the rover) condition the kriging
  kriging_refit: 20  # [updates] the residual variogram (length scale, variance, nugget) is refitted this often
  kriging_max_lag: 3.0  # [m] largest distance of the empirical variogram
  length_scale0: 1.0  # [m] kriging length scale until the variogram has enough pairs
  selfcheck: true  # [-] self-check: publish per distance band the mix the evidence supports (false: model roughsense publishes its richest part, e.g. full, from the first update)
  band_edges: [1.0, 2.0]  # [m] self-check distance bands (rover to cell centre) are split at these distances
  discount: 0.98  # [-] self-check: weight of the past per scored observation (memory 1/(1-discount))
  min_scored: 20.0  # [observations] self-check: a band keeps V_pc alone until this many (discounted) observations scored predictions in it
  prior_pc: 0.9  # [-] self-check: weight of V_pc alone before any evidence (the other models share the rest); the published mix stays within log(1/prior_pc)/blend_rate observations' error of V_pc
  share: 0.0  # [-] self-check: fixed share of the exponential weights (each observation returns this fraction of the mix to the prior), so that V_pc is back within a few observations when the terrain changes under a model that led (0: plain exponential weights)
  interval_rate: 0.05  # [-] intervals: step of the quantile levels of v_std / v_hw95 per scoring observation (adaptive conformal inference: up after a miss, down after a cover, so that the coverage stays nominal while the errors drift); 0: fixed 68.27 % / 95 % levels
  significance: 0.0  # [sigma] self-check: a model replaces V_pc alone only where its paired error difference to V_pc is below zero by this many standard errors (0: no test)
  early_z: 0.0  # [sigma] self-check: before min_scored, a band may already publish the models whose paired error difference to V_pc is below zero by this many standard errors after at least early_min observations (0: V_pc alone until min_scored)
  early_min: 5.0  # [observations] self-check: observations before early_z may let a model in
  margin: 0.0  # [-] self-check: a model replaces V_pc alone only if its error is lower by this fraction
  blend: true  # [-] self-check: exponential-weights blend of the models instead of the single best
  blend_rate: 4.0  # [1/(error*observation)] self-check: exponential weights: each observation that scores a band lowers a model's log-weight by rate * (its mean error - that of V_pc)

live:  # roughsense live: the ROS 2 graph (DDS) it joins, the QoS it reads with, the maps it publishes.
  domain_id: -1  # [-] DDS domain id (ROS_DOMAIN_ID); -1: the ROS_DOMAIN_ID environment variable, else 0
  imu_qos: sensor_data  # [-] QoS the IMU topic is read with (best effort matches any publisher) (one of: sensor_data, default, latched)
  imu_depth: 2000  # [messages] IMU messages the reader holds while the loop is busy (10 s at 200 Hz)
  cloud_qos: auto  # [-] QoS the cloud topic is read with; auto: latched (reliable, transient local) for a map, sensor_data for raw scans (bag.cloud_kind: scans) (one of: auto, sensor_data, default, latched)
  tf_qos: default  # [-] QoS of the TF topic (tf2_ros: reliable, volatile, depth 100) (one of: sensor_data, default, latched)
  speed_qos: sensor_data  # [-] QoS of the odometry / cmd_vel / joint_states topics (best effort matches reliable publishers too) (one of: sensor_data, default, latched)
  cmd_vel_type: geometry_msgs/msg/Twist  # [-] message type of bag.cmd_vel_topic on the graph (one of: geometry_msgs/msg/Twist, geometry_msgs/msg/TwistStamped)
  reorder_window: 0.2  # [s] live records are re-sorted by stamp within this window across topics (bag.reorder_window offline); a larger window tolerates later messages and adds latency
  publish_rate: 5.0  # [Hz] the corrected map is published after an update, at most this often
  topic_prefix: /roughsense  # [-] OccupancyGrid topics are PREFIX/<layer> (one per occupancy_layers entry)
  occupancy_layers: [v_corrected]  # [-] layers published as nav_msgs/OccupancyGrid (cost 0..100, -1 unknown)
  gridmap_topic: /roughsense/grid_map  # [-] grid_map_msgs/GridMap topic ('' for none)
  gridmap_layers: [v_pc, v_imu, v_corrected, v_std, observed, filled, z, n_points]  # [-] layers of the GridMap (float32, NaN unknown; [] for every layer)
  speed_mask_topic: /speed_filter_mask  # [-] Nav2 speed-filter mask (nav_msgs/OccupancyGrid, as `export --filter speed`) topic ('' for none)
  filter_info_topic: /costmap_filter_info  # [-] nav2_msgs/CostmapFilterInfo of the mask (the speed filter's filter_info_topic; '' for none)
  speed_mask_layer: v_corrected  # [-] layer the speed-filter mask is made of
  speed_min: 25.0  # [% or m/s] speed limit at V = 1 (speed_unit; percent: 0 < speed_min <= speed_max)
  speed_max: 100.0  # [% or m/s] speed limit at V = 0 (speed_unit; percent: at most 100)
  speed_unit: percent  # [-] unit of speed_min / speed_max: percent of the maximum speed (filter type 1) or m/s (type 2) (one of: percent, m/s)
