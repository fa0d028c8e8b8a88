"""The graph's nodes, one process each (``python -m radarpose_ros.nodes.<name>``, or the console script
of that name).

This package is imported before a node module's own imports. When the process was started to run a
node, stop signals are caught from here on (radarpose_ros.graph.signals): a stop during start-up ends the
node cleanly instead of with a KeyboardInterrupt traceback.
"""
import os as _os
import sys as _sys

from radarpose_ros.graph.signals import catch_stop_signals as _catch_stop_signals

_NODE_NAMES = {name[:-3] for name in _os.listdir(_os.path.dirname(__file__))
               if name.endswith(".py") and name != "__init__.py"}
# "-m" is sys.argv[0] while `python -m radarpose_ros.nodes.<name>` imports the packages of its module.
if _sys.argv and (_sys.argv[0] == "-m" or _os.path.basename(_sys.argv[0]) in _NODE_NAMES):
    _catch_stop_signals()
