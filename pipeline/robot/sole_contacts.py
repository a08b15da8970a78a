"""Sole contacts logged sample by sample from MuJoCo's arrays, turned into :meth:`Simulation.contact_state`'s
figures at the end (issue #24: the playback reads them every record).

:class:`ContactLog` records, at each :meth:`~ContactLog.add` (the simulation's data synced), only what the
contact state is made from: the raw ``mj_contactForce`` output, frame and position of each sole contact (the
geoms of the contacts classified by lookup tables built once; the forces written straight into buffers allocated
once, grown by doubling when a sample has more contacts than planned) and the two sole sites' poses; it answers at
once whether a robot geom other than a sole touches the environment (a fall). :meth:`~ContactLog.states` then
gives for every sample which soles touch, the ZMP of the soles' contact forces and its margin inside the support
polygon (the hull of the touching soles' corners), with the same floating-point operations as
:meth:`Simulation.contact_state` (bit-identical): the world forces in one batched product, the corners of all
samples in one vectorised call, the hull recomputed only when the touching corners change.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from pipeline.control.zmp import zmp_from_contact_forces
from pipeline.errors import RobotError
from pipeline.robot.simulation import Simulation, Vec


class ContactLog:
    """The sole contacts of up to ``size`` samples of one :class:`Simulation` (module docstring)."""

    def __init__(self, sim: Simulation, size: int, contacts_per_sample: int = 8) -> None:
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
        self.count = 0  # samples
        self.rows = 0  # sole contacts over all samples
        self.bounds = [0]  # sample i's contacts: rows bounds[i]:bounds[i + 1]
        self.touch: list[list[bool]] = []  # by sample: left and right sole touch
        self.sole: list[bool] = []  # by row: a sole contact (else another or a self-contact, not in the figures)
        self.robot_first: list[bool] = []  # by sole contact: the robot's geom is geom1
        self.site_pos = np.empty((size, 2, 3))
        self.site_mat = np.empty((size, 2, 9))
        capacity = max(1, contacts_per_sample * size)
        self.force = np.zeros((capacity, 6))  # by row, mj_contactForce: in the contact frame, on geom2 from geom1
        self.frame = np.empty((capacity, 9))
        self.pos = np.empty((capacity, 3))

    def add(self) -> bool:
        """Log the contacts of the current (synced) data as the next sample; True when a robot geom other than a
        sole touches the environment."""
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
        self.touch.append(touch)
        i = self.count
        self.site_pos[i] = d.site_xpos[self.sites]
        self.site_mat[i] = d.site_xmat[self.sites]
        self.count = i + 1
        return other

    def _grow(self, rows: int) -> None:
        """Room for at least ``rows`` sole contacts (the buffers doubled, the logged rows kept)."""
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
        n = self.count
        sole = np.flatnonzero(np.array(self.sole, dtype=bool))
        frames = np.swapaxes(self.frame[sole].reshape(-1, 3, 3), -1, -2)  # frame rows are the axes (world)
        local = np.ascontiguousarray(self.force[sole, :3])
        world = (frames @ local[:, :, None])[:, :, 0]
        forces = np.where(np.array(self.robot_first, dtype=bool)[:, None], -world, world)  # the force on the robot
        points = self.pos[sole]
        bounds = np.searchsorted(sole, self.bounds).tolist()  # sample i's sole contacts: bounds[i]:bounds[i + 1]
        rotation = np.swapaxes(self.site_mat[:n].reshape(n, 2, 3, 3), -1, -2)
        corners = self.site_pos[:n, :, None, :] + self.local @ rotation  # (n, 2, 4, 3)
        touch = np.array(self.touch, dtype=bool).reshape(n, 2)
        zmp = np.full((n, 2), np.nan)
        for i in range(n):
            a, b = bounds[i], bounds[i + 1]
            zmp[i] = zmp_from_contact_forces(points[a:b], forces[a:b])
        margin = [math.nan] * n
        corner_xy = corners[..., :2].tolist()  # (n, 2, 4, 2) as Python floats
        key: tuple[tuple[int, ...], list[list[float]]] | None = None
        hull: list[tuple[float, float]] = []
        for i, ((left, right), (zx, zy)) in enumerate(zip(self.touch, zmp.tolist(), strict=True)):
            sides = (0, 1) if left and right else (0,) if left else (1,) if right else ()
            if not sides:
                continue
            corner = [p for side in sides for p in corner_xy[i][side]]
            if key is None or key[0] != sides or key[1] != corner:
                key, hull = (sides, corner), hull_of(corner)
            margin[i] = distance_inside(zx, zy, hull)
        return touch, zmp, np.array(margin)


def hull_of(points: list[list[float]]) -> list[tuple[float, float]]:
    """:func:`pipeline.control.support.convex_hull` of 2-D ``points`` on Python floats, as a list of vertices
    (the same scan and arithmetic, without numpy's per-call cost on the few corners of a support polygon)."""
    pts = sorted(set(map(tuple, points)))
    if len(pts) <= 2:
        return [(p[0], p[1]) for p in pts]
    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2:
            o, a = lower[-2], lower[-1]
            if not (a[0] - o[0]) * (p[1] - o[1]) - (a[1] - o[1]) * (p[0] - o[0]) <= 0:
                break
            lower.pop()
        lower.append((p[0], p[1]))
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2:
            o, a = upper[-2], upper[-1]
            if not (a[0] - o[0]) * (p[1] - o[1]) - (a[1] - o[1]) * (p[0] - o[0]) <= 0:
                break
            upper.pop()
        upper.append((p[0], p[1]))
    return lower[:-1] + upper[:-1]


def distance_inside(px: float, py: float, hull: list[tuple[float, float]]) -> float:
    """:func:`pipeline.control.support.signed_distance` of the point (``px``, ``py``) to the CCW polygon ``hull``
    (vertices as from :func:`hull_of`), the same arithmetic on Python floats: > 0 inside, NaN for a NaN point or
    an empty hull."""
    if not hull or not (math.isfinite(px) and math.isfinite(py)):
        return math.nan
    if len(hull) == 1:
        dx, dy = px - hull[0][0], py - hull[0][1]
        return -math.sqrt(dx * dx + dy * dy)
    dist = math.inf
    inside = True
    for (ax, ay), (bx, by) in zip(hull, hull[1:] + hull[:1], strict=True):
        ex, ey = bx - ax, by - ay
        rx, ry = px - ax, py - ay
        t = min(max((rx * ex + ry * ey) / max(ex * ex + ey * ey, 1e-300), 0.0), 1.0)
        dx, dy = px - (ax + t * ex), py - (ay + t * ey)
        dist = min(dist, math.sqrt(dx * dx + dy * dy))
        inside = inside and ex * ry - ey * rx >= 0
    if len(hull) < 3:
        return -dist
    return dist if inside else -dist
