"""The laser tick's compiled geometry (pose at the tick, rays, exact cull): ``uavsim.flight.body_rays``,
where the compiled physics loop can call it too; re-exported here for the sensors."""

from uavsim.flight.body_rays import CULL_EPS_M, FAST, laser_tick_geometry, segment_may_hit

__all__ = ["CULL_EPS_M", "FAST", "laser_tick_geometry", "segment_may_hit"]
