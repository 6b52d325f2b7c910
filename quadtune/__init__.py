"""quadtune: tune a structural-synthesis quadrotor trajectory controller and analyse PX4 flights."""

__version__ = "0.1.0"
