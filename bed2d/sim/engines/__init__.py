"""One module an engine, each the only place that knows its library: pymunk_engine (bed2d.sim.world
behind the interface of bed2d.sim.engine) and box2d_engine (pyb2d3, the optional extra bed2d[box2d])."""
