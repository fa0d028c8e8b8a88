"""Signal processing: range-Doppler, CFAR, MVDR, point clouds, channel calibration, and the pipeline that chains them. No ROS import."""
