"""The root of the project's errors. No ROS import.

Every error that names a user's mistake or a broken input (a .cfg, a bag, a model, a parameter, a
packet) is a ``RadarposeError``, beside the built-in class it has always been (ValueError,
RuntimeError, ...), so that ``except RadarposeError`` takes them all and existing handlers still work.
"""
from __future__ import annotations


class RadarposeError(Exception):
    """An error of radarpose_ros whose message names the cause (and the file, line or field)."""
