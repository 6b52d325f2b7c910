"""MAVLink side of quadtune (pymavlink): links, the parameter protocol, .params files, upload.

Submodules are imported on demand so that ``import quadtune.mavlink`` stays cheap; pymavlink
itself loads only when a :class:`~quadtune.mavlink.link.MavutilLink` is opened.
"""
