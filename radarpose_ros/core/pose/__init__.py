"""Skeletons: the CNN's input features and model, height adaptation, smoothing, metrics, people and tracks. No ROS import."""
