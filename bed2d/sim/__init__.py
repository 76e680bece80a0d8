"""The simulator (pymunk; never matplotlib): the world, pouring and settling a bed, the bed cache, the drop."""
