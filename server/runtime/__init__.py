"""The service's runtime: deadline timers, the algorithm core it drives, and the lifespan object."""
