"""One helper for the standing tests: a robot's stand pose held under its position servos."""

from __future__ import annotations

import numpy as np

from pipeline.robot.model import Robot
from pipeline.robot.simulation import ContactState, Simulation


def stand(robot: Robot, steps: int = 10_000, every: int = 10,
          timestep: float = 0.001) -> tuple[Simulation, float, list[ContactState], np.ndarray, np.ndarray]:
    """Hold the ``stand`` pose for ``steps`` physics steps: the simulation, the start base height [m], the
    contact state and base height every ``every`` steps, and each sole site's displacement (2, 3) [m]."""
    sim = Simulation(robot, timestep=timestep)
    sim.reset(robot.pose_q("stand"))
    feet = robot.description.feet
    soles = [sim.model.site(s).id for s in (feet.left_sole_site, feet.right_sole_site)]
    z0, soles0 = float(sim.data.qpos[2]), sim.data.site_xpos[soles].copy()
    states, heights = [], []
    for step in range(steps):
        sim.step()
        if step % every == 0:
            states.append(sim.contact_state())
            heights.append(float(sim.data.qpos[2]))
    sim.sync()
    return sim, z0, states, np.array(heights), sim.data.site_xpos[soles] - soles0
