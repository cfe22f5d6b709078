"""Live visualisation in rerun: options, stream, robot model, loop sink, layout, replay.

Importing this package does not import rerun; the modules that log import it on use.
"""

from hgcli.viz.options import RerunMode, RerunOptions

__all__ = ["RerunMode", "RerunOptions"]
