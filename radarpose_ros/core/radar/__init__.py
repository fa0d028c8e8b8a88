"""The radar: its .cfg, its CLI, ADC words and frames, the mounting, test patterns. No ROS import."""
