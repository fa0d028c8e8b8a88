"""Offline tools: bags, importers, simulation to bags and datasets, evaluation, processing, repair, calibration, plots. No ROS import."""
