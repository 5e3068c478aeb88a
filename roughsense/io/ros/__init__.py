"""ROS message helpers without ROS: typestores, headers and stamps (:mod:`.messages`),
``sensor_msgs/PointCloud2`` decoding and encoding (:mod:`.pointcloud2`), the TF tree
(:mod:`.tf_tree`)."""
