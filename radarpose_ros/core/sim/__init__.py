"""The FMCW radar simulator: signal model, bodies, motion capture, scenes. No ROS import."""
