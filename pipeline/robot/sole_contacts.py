"""Sole contacts logged sample by sample from MuJoCo's arrays, turned into :meth:`Simulation.contact_state`'s
figures a chunk of samples at a time (issue #24: the playback reads them every record).

:class:`ContactLog` records, at each :meth:`~ContactLog.add` (the simulation's data synced), only what the
contact state is made from: the raw ``mj_contactForce`` output, frame and position of each contact (the geoms of
the contacts classified by lookup tables built once; the forces written straight into buffers allocated once,
grown by doubling when a chunk has more contacts than planned) and the two sole sites' poses; it answers at once
whether a robot geom other than a sole touches the environment (a fall). Every ``chunk`` samples (and at
:meth:`~ContactLog.states`) the logged chunk becomes, for each sample, which soles touch, the ZMP of the soles'
contact forces and its margin inside the support polygon (the hull of the touching soles' corners), with the same
floating-point operations as :meth:`Simulation.contact_state` (bit-identical): the world forces of the chunk in
one batched product, its sole corners in one vectorised call, the hull and margin on Python floats
(:func:`hull_of`, :func:`distance_inside`), the hull recomputed only when the touching corners change. The raw
buffers hold one chunk, so an hour-long playback's memory stays that of its recorded figures.
"""

from __future__ import annotations

import mujoco
import numpy as np

from pipeline.control.support import distance_inside, hull_of
from pipeline.control.zmp import zmp_from_contact_forces
from pipeline.errors import RobotError
from pipeline.robot.simulation import Simulation, Vec


class ContactLog:
    """The sole contacts of up to ``size`` samples of one :class:`Simulation` (module docstring)."""

    def __init__(self, sim: Simulation, size: int, chunk: int = 1024, contacts_per_sample: int = 8) -> None:
        self.sim = sim
        m = sim.model
        feet = sim.robot.description.feet
        self.robot_geom: list[bool] = (np.asarray(m.geom_bodyid) != 0).tolist()  # by geom: the robot's own
        self.side: list[int] = [-1] * m.ngeom  # by geom: 0 left sole, 1 right sole, −1 neither
        sites: list[int] = []
        for side, (geom, site) in enumerate(((feet.left_sole_geom, feet.left_sole_site),
                                             (feet.right_sole_geom, feet.right_sole_site))):
            gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, geom)
            sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site)
            if gid < 0 or sid < 0:
                raise RobotError(f"{sim.robot.description.scene}: no geom {geom!r} or site {site!r} "
                                 "(named in robot.toml [feet])")
            self.side[gid] = side
            sites.append(int(sid))
        self.sites = sites
        hx, hy = feet.sole_size[0] / 2, feet.sole_size[1] / 2
        self.local = np.array([[hx, hy, 0.0], [-hx, hy, 0.0], [-hx, -hy, 0.0], [hx, -hy, 0.0]])
        self.count = 0  # samples logged
        self.done = 0  # samples turned into figures
        self.chunk = max(1, chunk)
        # the figures of every sample
        self.touch = np.zeros((size, 2), dtype=bool)
        self.zmp = np.full((size, 2), np.nan)
        self.margin = np.full(size, np.nan)
        self.site_pos = np.empty((size, 2, 3))
        self.hull_key: tuple[tuple[int, ...], list[list[float]]] | None = None
        self.hull: list[tuple[float, float]] = []
        # the raw log of the samples done .. count (one chunk at most)
        self.site_mat = np.empty((self.chunk, 2, 9))
        capacity = max(1, contacts_per_sample * self.chunk)
        self.force = np.zeros((capacity, 6))  # by row, mj_contactForce: in the contact frame, on geom2 from geom1
        self.frame = np.empty((capacity, 9))
        self.pos = np.empty((capacity, 3))
        self._clear()

    def _clear(self) -> None:
        """An empty raw log (the figures of the samples before it are made)."""
        self.rows = 0  # contacts logged in the chunk
        self.bounds = [0]  # the chunk's sample k: rows bounds[k]:bounds[k + 1]
        self.touching: list[list[bool]] = []  # by sample of the chunk: left and right sole touch
        self.sole: list[bool] = []  # by row: a sole contact (else another or a self-contact, not in the figures)
        self.robot_first: list[bool] = []  # by sole contact: the robot's geom is geom1

    def add(self) -> bool:
        """Log the contacts of the current (synced) data as the next sample; True when a robot geom other than a
        sole touches the environment."""
        if self.count - self.done == self.chunk:
            self._figures()
        m, d = self.sim.model, self.sim.data
        row, ncon = self.rows, d.ncon
        if row + ncon > len(self.force):
            self._grow(row + ncon)
        robot_geom, side_of, force, sole = self.robot_geom, self.side, self.force, self.sole
        touch = [False, False]
        other = False
        if ncon:
            contact = d.contact
            for c, (g1, g2) in enumerate(contact.geom.tolist()):
                first = robot_geom[g1]
                robot_g, env_g = (g1, g2) if first else (g2, g1)
                side = -1 if robot_geom[env_g] else side_of[robot_g]  # a self-contact: no side either
                sole.append(side >= 0)
                if side < 0:
                    other = other or not robot_geom[env_g]
                    continue
                mujoco.mj_contactForce(m, d, c, force[row + c])
                self.robot_first.append(first)
                touch[side] = True
            self.frame[row: row + ncon] = contact.frame
            self.pos[row: row + ncon] = contact.pos
            self.rows = row + ncon
        self.bounds.append(self.rows)
        self.touching.append(touch)
        i = self.count
        self.site_pos[i] = d.site_xpos[self.sites]
        self.site_mat[i - self.done] = d.site_xmat[self.sites]
        self.count = i + 1
        return other

    def _grow(self, rows: int) -> None:
        """Room for at least ``rows`` contacts in the chunk (the buffers doubled, the logged rows kept)."""
        capacity = max(rows, 2 * len(self.force))
        for name in ("force", "frame", "pos"):
            old = getattr(self, name)
            new = np.zeros((capacity, *old.shape[1:]))
            new[: self.rows] = old[: self.rows]
            setattr(self, name, new)

    def sole_positions(self) -> Vec:
        """World positions (samples, 2, 3) of the left and right sole sites of each sample."""
        return self.site_pos[: self.count].copy()

    def states(self) -> tuple[np.ndarray, Vec, Vec]:
        """For each logged sample: which soles touch (samples, 2) bool, the ZMP (samples, 2) [m] (NaN without
        sole contact) and its signed distance inside the support polygon (samples,) [m] (NaN without one), as
        :meth:`Simulation.contact_state` gives them."""
        self._figures()
        n = self.count
        return self.touch[:n].copy(), self.zmp[:n].copy(), self.margin[:n].copy()

    def _figures(self) -> None:
        """The figures of the logged chunk (samples done .. count), then an empty raw log."""
        start, n = self.done, self.count - self.done
        if n == 0:
            return
        sole = np.flatnonzero(np.array(self.sole, dtype=bool))
        frames = np.swapaxes(self.frame[sole].reshape(-1, 3, 3), -1, -2)  # frame rows are the axes (world)
        local = np.ascontiguousarray(self.force[sole, :3])
        world = (frames @ local[:, :, None])[:, :, 0]
        forces = np.where(np.array(self.robot_first, dtype=bool)[:, None], -world, world)  # the force on the robot
        points = self.pos[sole]
        bounds = np.searchsorted(sole, self.bounds).tolist()  # sample k's sole contacts: bounds[k]:bounds[k + 1]
        rotation = np.swapaxes(self.site_mat[:n].reshape(n, 2, 3, 3), -1, -2)
        corners = self.site_pos[start: start + n, :, None, :] + self.local @ rotation  # (n, 2, 4, 3)
        self.touch[start: start + n] = self.touching
        zmp = self.zmp[start: start + n]
        for k in range(n):
            zmp[k] = zmp_from_contact_forces(points[bounds[k]: bounds[k + 1]], forces[bounds[k]: bounds[k + 1]])
        corner_xy = corners[..., :2].tolist()  # (n, 2, 4, 2) as Python floats
        key, hull = self.hull_key, self.hull
        margin = self.margin
        for k, ((left, right), (zx, zy)) in enumerate(zip(self.touching, zmp.tolist(), strict=True)):
            sides = (0, 1) if left and right else (0,) if left else (1,) if right else ()
            if not sides:
                continue
            corner = [p for side in sides for p in corner_xy[k][side]]
            if key is None or key[0] != sides or key[1] != corner:
                key, hull = (sides, corner), hull_of(corner)
            margin[start + k] = distance_inside(zx, zy, hull)
        self.hull_key, self.hull = key, hull
        self.done = self.count
        self._clear()
