"""Random cluttered worlds ahead of the aircraft (spheres, boxes, cylinders, ellipsoids; one in five
moving), for benchmarks and tests."""

from __future__ import annotations

import numpy as np

from uavsim.world.obstacles import Linear, Obstacle, Shape, Static

ALT_M = 50.0


def random_obstacles(n: int, rng: np.random.Generator) -> list[Obstacle]:
    """n obstacles ahead of and around the aircraft (x in [10, 150] m), one in five moving."""
    shapes = [Shape.SPHERE, Shape.BOX, Shape.CYLINDER, Shape.ELLIPSOID]
    out = []
    for i in range(n):
        shape = shapes[i % 4]
        c = (rng.uniform(10, 150), rng.uniform(-60, 60), ALT_M + rng.uniform(-15, 15))
        size = {Shape.SPHERE: (rng.uniform(0.5, 3),), Shape.BOX: tuple(rng.uniform(0.5, 4, 3)),
                Shape.CYLINDER: (rng.uniform(0.3, 2), rng.uniform(2, 20)),
                Shape.ELLIPSOID: tuple(rng.uniform(0.5, 3, 3))}[shape]
        motion = Linear(c, tuple(rng.uniform(-15, 15, 3) * [1, 1, 0.2])) if i % 5 == 4 else Static(c)
        out.append(Obstacle(f"o{i}", shape, size, motion, yaw_rad=float(rng.uniform(0, 3))))
    return out
