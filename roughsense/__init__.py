"""RoughSense: terrain-induced rover vibration cost maps from a LiDAR map and IMU feedback.

The method of Garcia, Aravecchia and Olivares-Mendez, "RoughSense: Lightweight Terrain-Induced
Rover Vibration Prediction Using Point Clouds and IMU Feedback": per-cell RANSAC plane RMSE as
the exteroceptive prediction V_pc, the notch-filtered, speed-normalised IMU acceleration std as
the observation V_imu, and an online RLS fit V_corrected = alpha * V_pc + beta.
"""

__version__ = "0.1.0"
