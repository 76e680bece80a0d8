"""Friction mixing: the coefficient that acts in each kind of contact is the configured one."""

import math
from pathlib import Path

import numpy as np
import pymunk
import pytest

from bed2d.spec import Config
from bed2d.sim.projectile import add_projectile
from bed2d.sim.world import add_grains, make_space


@pytest.mark.parametrize("mu, mu_wall, mu_proj", [(0.5, 0.3, 0.8), (0.2, 0.6, 0.1)])
def test_effective_friction_of_each_contact(mu, mu_wall, mu_proj):
    cfg = Config().replace(bed={"friction": mu, "wall_friction": mu_wall, "restitution": 0.25},
                           projectile={"friction": mu_proj})
    space = make_space(cfg.bed, cfg.solver)
    r = cfg.bed.grain_diameter / 2
    # two grains on the floor, slightly overlapping; the projectile on top of the first
    bodies = add_grains(space, cfg.bed, np.array([r, r]), np.array([[0.05, 0.99 * r], [0.05 + 1.98 * r, 0.99 * r]]))
    proj = add_projectile(space, cfg.bed, cfg.projectile, (0.05, 1.98 * r + cfg.projectile.diameter / 2), (0, 0))
    space.step(cfg.solver.dt)
    seen, arbiters = {}, []
    bodies[0].each_arbiter(arbiters.append)
    for arb in arbiters:
        a, b = (shape.body for shape in arb.shapes)
        other = b if a is bodies[0] else a
        kind = "wall" if other.body_type == pymunk.Body.STATIC else ("projectile" if other is proj else "grain")
        seen[kind] = (arb.friction, arb.restitution)
    assert math.isclose(seen["grain"][0], mu)
    assert math.isclose(seen["wall"][0], mu_wall)
    assert math.isclose(seen["projectile"][0], mu_proj)
    for kind in seen:
        assert math.isclose(seen[kind][1], 0.25)


def test_projectile_wall_contact_mixes_to_the_stated_product():
    # pymunk multiplies the shapes' values: mu_proj * mu_wall / mu, as BedSpec's docstring says
    cfg = Config().replace(bed={"friction": 0.5, "wall_friction": 0.3}, projectile={"friction": 0.8})
    space = make_space(cfg.bed, cfg.solver)
    r = cfg.projectile.diameter / 2
    proj = add_projectile(space, cfg.bed, cfg.projectile, (0.05, 0.99 * r), (0, 0))  # resting on the floor
    space.step(cfg.solver.dt)
    arbiters = []
    proj.each_arbiter(arbiters.append)
    assert len(arbiters) == 1
    assert math.isclose(arbiters[0].friction, 0.8 * 0.3 / 0.5)


def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * 4096 / 2**20


@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="reads the RSS from /proc (Linux)")
def test_batch_buffers_free_their_arrays():
    """pymunk's own Buffer never frees its C arrays; bed2d's must, or a long sweep grows without bound."""
    import gc
    import pymunk.batch
    from bed2d.sim.world import batch_buffer
    space = pymunk.Space()
    for i in range(20_000):
        body = pymunk.Body(1.0, 1.0)
        body.position = (i, 0.0)
        space.add(body)
    fields = pymunk.batch.BodyFields.BODY_ID | pymunk.batch.BodyFields.POSITION | pymunk.batch.BodyFields.VELOCITY
    for _ in range(5):  # the allocator's first requests
        pymunk.batch.get_space_bodies(space, fields, batch_buffer())
    gc.collect()
    before = _rss_mb()
    for _ in range(100):  # each fills about 0.8 MB of arrays
        pymunk.batch.get_space_bodies(space, fields, batch_buffer())
    gc.collect()
    assert _rss_mb() - before < 20
