"""Readers and writers: point clouds (Open3D), CSV (pandas), bags (rosbags), atomic outputs."""
