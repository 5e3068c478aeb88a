"""Files and ROS: point clouds (Open3D), IMU CSV (pandas), cost-map npz / PLY, the run-folder
schema (:mod:`.runfolder`: every output file name of a run), bags (:mod:`.bags`), ROS messages
(:mod:`.ros`), exports (:mod:`.export`, one module per format), atomic writes. May import core,
never viz, app, cli or simulate. The names below are imported on first use."""

from roughsense.lazy import attach

__getattr__, __dir__, __all__ = attach(
    __name__,
    {
        "atomic_path": "roughsense.io.atomic",
        "atomic_write_text": "roughsense.io.atomic",
        "atomic_write_bytes": "roughsense.io.atomic",
        "CloudFile": "roughsense.io.clouds",
        "read_cloud": "roughsense.io.clouds",
        "write_cloud": "roughsense.io.clouds",
        "read_imu_csv": "roughsense.io.imu_csv",
        "read_speed_csv": "roughsense.io.imu_csv",
        "load_imu_run": "roughsense.io.imu_csv",
        "save_costmap": "roughsense.io.costmap_file",
        "load_costmap": "roughsense.io.costmap_file",
        "write_costmap_ply": "roughsense.io.costmap_ply",
        "load_costmap_source": "roughsense.io.costmap_source",
        "save_config": "roughsense.io.config_file",
        "open_bag": "roughsense.io.bags",
        "bag_info": "roughsense.io.bags",
        "write_bag": "roughsense.io.bags",
    },
)
