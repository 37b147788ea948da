"""Material coefficients of the grid for shaped scatterers (:class:`scatter.Shapes`), from their true boundaries.

The rules are those of :mod:`scatter.fdtd.materials` for discs (penetrable: harmonic mean of
``K = rho c^2`` over the cell, arithmetic mean of ``rho`` over the face's dual cell; rigid: finite-volume
cut cells ``b = alpha / rho``, ``K / max(nu, C^2 sum_f alpha_f / 1.9)``; soft: ``p = 0`` at the nodes
inside, ghost-fluid faces ``b / max(theta, theta_min)``; the 4th-order stencil blended to 2nd order by
``w = clip((d - 1.5 dx) / dx, 0, 1)``), with each closed-form disc quantity replaced by its counterpart
on the shape's dense polygon (shapely, :meth:`scatter.Shapes.polygons`, 2048 vertices: a chord
sagitta of ``~1e-6`` of the size, far below a cell):

- area fraction of a cell or of a face's dual cell: ``|cell cap S| / dx^2`` (clipped where the cell
  can be cut, ``|d| < dx / sqrt(2)`` at its centre);
- aperture loss of a face: ``|face cap S| / dx``;
- ``d``, the signed distance to the boundary (negative inside), of face midpoints (order blend) and
  nodes (a soft shape's nodes inside have ``d < 0``);
- ``theta``, the crossing of the segment from a fluid node to a soft node inside that is nearest the
  fluid node, as a fraction of ``dx``.

The coefficients are computed vectorized over each shape's box: once for static shapes, again
after each jump of :meth:`scatter.fdtd.Simulation.move_to` (too slow for a rebuild every step).
"""

from __future__ import annotations

import math

import numpy as np

from .driver import cylinder_boxes
from .materials import PENETRABLE, RIGID, SOFT, TINY, CylinderArrays

__all__ = ["fill_shapes", "check_resolved", "RESOLVED_CELLS"]

#: A shape must be at least this many cells thick everywhere: a soft part thinner than ~sqrt(2) dx
#: can hold no node, and the ghost-fluid rule sees only the nodes inside (2 leaves a margin).
RESOLVED_CELLS = 2.0


def check_resolved(shapes, dx: float) -> None:
    """Raise ``ValueError`` naming the shape if part of one is thinner than ``RESOLVED_CELLS dx``.

    The test is a morphological opening by a disc of radius ``r = RESOLVED_CELLS dx / 2``: the shape
    minus its opening ``(S - r) + r`` is what a disc of diameter ``RESOLVED_CELLS dx`` cannot reach,
    so its Hausdorff distance to ``S`` exceeds ``r`` only where ``S`` has a neck or fin thinner than the
    disc (smooth corners of curvature radius below ``r`` stay within ``(sqrt 2 - 1) r``).

    Args:
        shapes: the :class:`scatter.Shapes`.
        dx: the grid's cell size, m.
    """
    r = 0.5 * RESOLVED_CELLS * dx
    for j, poly in enumerate(shapes.polygons()):
        opened = poly.buffer(-r).buffer(r)
        if opened.is_empty or poly.hausdorff_distance(opened) > r:
            raise ValueError(
                f"shape {j} ({shapes.curves[j]!r} at {shapes.centers[j].tolist()} m) has parts thinner than "
                f"{RESOLVED_CELLS:g} cells ({RESOLVED_CELLS * dx:.4g} m at the grid's dx = {dx:.4g} m), which the "
                "FDTD cannot resolve; refine the grid (more points_per_wavelength) or thicken the shape"
            )


#: Nearest vertices whose two edges each point measures: with 8, the vertices within the exactness
#: radius of :class:`_Boundary` are nearly always all among them (the others go to shapely).
_NEAREST = 8

#: Every rule reads the signed distance within 2.5 dx of the boundary (the order blend; the cut
#: tests within 0.71 dx), so it is measured within this many cells and clipped beyond.
BAND_CELLS = 3.0


#: Side, in cells, of the tiles that :meth:`_Boundary.intersection` clips the polygon to first.
TILE_CELLS = 8


class _Boundary:
    """A placed shape's polygon with a k-d tree of its vertices, for exact signed distances near it.

    Each point measures the edges at its ``_NEAREST`` nearest vertices within a radius ``R``. The
    nearest point ``q`` of the boundary, at distance ``d``, lies on an edge ``[a, b]`` no longer than
    ``L`` (the longest edge), and the endpoint nearer to ``q`` lies within ``sqrt(d^2 + L^2 / 4)`` of
    the point (``q`` is the foot of the perpendicular or an endpoint itself). So with
    ``R = sqrt(band^2 + L^2 / 4)``:

    - a point with no vertex within ``R`` is farther than ``band``;
    - a point with fewer than ``_NEAREST`` there has every vertex within ``R`` measured: the distance
      found is exact where it is at most ``band``, and the true one exceeds ``band`` where it is not;
    - a point with ``_NEAREST`` there is exact where its farthest one lies beyond
      ``sqrt(d^2 + L^2 / 4)`` with the ``d`` found; elsewhere (points about equally far from distant
      parts of the curve) shapely measures it.

    Within ``band`` the numbers are ``shapely.distance``'s to rounding; the tree prunes the far
    points that shapely measures against every one of the 2048 edges.

    The clips (:meth:`intersection`) cut small pieces (a cell, a face, a segment of length ``dx``
    about a centre) out of the polygon's part in the tile of ``TILE_CELLS`` cells that holds their
    centre, grown by one cell, so each costs the vertices of that tile rather than all 2048:
    ``g cap S = g cap (S cap tile)`` for every ``g`` inside the tile, the same geometry.
    """

    def __init__(self, poly, dx):
        from scipy.spatial import cKDTree

        self.poly, self.dx = poly, float(dx)
        self.verts = np.asarray(poly.exterior.coords)[:-1]
        self.edge = float(np.max(np.linalg.norm(np.roll(self.verts, -1, axis=0) - self.verts, axis=1)))
        self.tree = cKDTree(self.verts)
        self._pieces: dict = {}

    def intersection(self, geoms, x, y, ring=False):
        """``geoms cap S`` (or ``cap`` its boundary curve if ``ring``) of shapely geometries that each
        lie within one cell of their centres ``(x, y)`` (1-D arrays, m); an object array."""
        import shapely

        out = np.empty(len(geoms), dtype=object)
        size = TILE_CELLS * self.dx
        keys = np.stack([np.floor(np.asarray(x) / size), np.floor(np.asarray(y) / size)], axis=1).astype(np.int64)
        tiles, which = np.unique(keys, axis=0, return_inverse=True)
        for t, (ix, iy) in enumerate(tiles):
            key = (int(ix), int(iy), ring)
            piece = self._pieces.get(key)
            if piece is None:
                tile = shapely.box(
                    ix * size - self.dx, iy * size - self.dx, (ix + 1) * size + self.dx, (iy + 1) * size + self.dx
                )
                piece = self._pieces[key] = shapely.intersection(self.poly.exterior if ring else self.poly, tile)
            sel = np.flatnonzero(which.ravel() == t)
            out[sel] = shapely.intersection(geoms[sel], piece)
        return out

    def signed_distance(self, x, y, band):
        """Signed distance (m) of the points (x, y) to the boundary, negative inside, clipped to
        ``[-band, band]``; shaped as x."""
        import shapely

        pts = np.stack([np.ravel(x), np.ravel(y)], axis=1)
        n = len(self.verts)
        k = min(_NEAREST, n)
        reach = math.sqrt(band * band + 0.25 * self.edge**2) * (1 + 1e-12)
        far, near = self.tree.query(pts, k=k, distance_upper_bound=reach)
        far, near = far.reshape(len(pts), k), near.reshape(len(pts), k)
        d = np.full(len(pts), float(band))
        some = np.isfinite(far[:, 0])
        if some.any():
            far, near = far[some], near[some]
            found = np.isfinite(far)
            near = np.where(found, near, near[:, :1])  # missing neighbours repeat the nearest
            start = np.concatenate([near, (near - 1) % n], axis=1)  # the edges from and to each vertex
            a = self.verts[start]
            ab = self.verts[(start + 1) % n] - a
            ap = pts[some][:, None, :] - a
            t = np.clip(np.einsum("ijk,ijk->ij", ap, ab) / np.einsum("ijk,ijk->ij", ab, ab), 0.0, 1.0)
            ds = np.min(np.hypot(ap[..., 0] - t * ab[..., 0], ap[..., 1] - t * ab[..., 1]), axis=1)
            unsure = found[:, -1] & (far[:, -1] <= np.sqrt(ds * ds + 0.25 * self.edge**2) * (1 + 1e-12))
            if unsure.any():
                idx = np.flatnonzero(some)[unsure]
                ds[unsure] = shapely.distance(self.poly.exterior, shapely.points(pts[idx]))
            d[some] = np.minimum(ds, band)
        d = d.reshape(np.shape(x))
        return np.where(shapely.contains_xy(self.poly, x, y), -d, d)


def _area_fraction(boundary, x, y, d, dx):
    """``|square cap S| / dx^2`` of the squares of side dx centred at (x, y) with centre distances d."""
    import shapely

    h = 0.5 * dx
    out = (d < 0).astype(float)
    cut = np.abs(d) < math.sqrt(0.5) * dx * (1 + 1e-9)
    if cut.any():
        boxes = shapely.box(x[cut] - h, y[cut] - h, x[cut] + h, y[cut] + h)
        out[cut] = np.clip(shapely.area(boundary.intersection(boxes, x[cut], y[cut])) / (dx * dx), 0.0, 1.0)
    return out


def _segment_fraction(boundary, x, y, d, dx, along_x):
    """``|face cap S| / dx`` of the faces of length dx centred at (x, y) (vertical ones for x faces)."""
    import shapely

    h = 0.5 * dx
    out = (d < 0).astype(float)
    cut = np.abs(d) < h * (1 + 1e-9)
    if cut.any():
        xc, yc = x[cut], y[cut]
        ends = (xc, yc - h, xc, yc + h) if along_x else (xc - h, yc, xc + h, yc)
        lines = shapely.linestrings(np.stack([np.stack(ends[:2], -1), np.stack(ends[2:], -1)], 1))
        out[cut] = np.clip(shapely.length(boundary.intersection(lines, xc, yc)) / dx, 0.0, 1.0)
    return out


def _crossing(boundary, ax, ay, bx, by, dx):
    """For nodes A in the fluid and B inside, the fraction of AB (length dx) from A to its nearest
    crossing of the boundary."""
    import shapely

    lines = shapely.linestrings(np.stack([np.stack([ax, ay], -1), np.stack([bx, by], -1)], 1))
    cut = boundary.intersection(lines, 0.5 * (ax + bx), 0.5 * (ay + by), ring=True)
    hits, index = shapely.get_coordinates(cut, return_index=True)
    out = np.ones(ax.shape)
    np.minimum.at(out, index, np.hypot(hits[:, 0] - ax[index], hits[:, 1] - ay[index]) / dx)
    return out


class _Sums:
    """Per-element sums over the shapes of :func:`materials._cell` and :func:`materials._face`."""

    def __init__(self, n):
        cells, xf, yf = (n, n), (n, n + 1), (n + 1, n)
        self.nu_f, self.comp, self.nonrigid = np.ones(cells), np.zeros(cells), np.zeros(cells)
        self.soft_in, self.soft_near, self.has_rigid, self.cells = (np.zeros(cells, bool) for _ in range(4))
        self.faces = {}
        for along_x, shape in ((True, xf), (False, yf)):
            self.faces[along_x] = dict(
                beta_f=np.ones(shape),
                mass=np.zeros(shape),
                vol=np.ones(shape),
                open_=np.ones(shape),
                w=np.ones(shape),
                theta=np.ones(shape),
                both_soft=np.zeros(shape, bool),
                mask=np.zeros(shape, bool),
            )


def _add_cells(s, boundary, kind, kint, k0, sl, x, y, dx):
    """One shape's terms on the cells ``sl`` (centres x, y)."""
    d = boundary.signed_distance(x, y, BAND_CELLS * dx)
    f = _area_fraction(boundary, x, y, d, dx)
    s.cells[sl] = True
    s.nu_f[sl] -= f
    if kind == PENETRABLE:
        s.comp[sl] += f / kint
        s.nonrigid[sl] += f
    elif kind == SOFT:
        s.comp[sl] += f / k0
        s.nonrigid[sl] += f
        s.soft_in[sl] |= d < 0
        s.soft_near[sl] |= d < dx
    else:
        s.has_rigid[sl] = True


def _add_faces(face, boundary, kind, rho, rho0, sl, x, y, dx, along_x, d_nodes):
    """One shape's terms on the faces ``sl`` (midpoints x, y); ``d_nodes`` (A, B), the signed
    distances of the pressure nodes before and after each face (soft shapes only)."""
    d = boundary.signed_distance(x, y, BAND_CELLS * dx)
    beta = _area_fraction(boundary, x, y, d, dx)
    face["mask"][sl] = True
    face["beta_f"][sl] -= beta
    if kind == PENETRABLE:
        face["mass"][sl] += beta * rho
        return
    face["w"][sl] = np.minimum(face["w"][sl], np.clip((d - 1.5 * dx) / dx, 0.0, 1.0))
    if kind == RIGID:
        face["open_"][sl] -= _segment_fraction(boundary, x, y, d, dx, along_x)
        face["vol"][sl] -= beta
        return
    face["mass"][sl] += beta * rho0
    ina, inb = d_nodes[0] < 0, d_nodes[1] < 0
    face["both_soft"][sl] |= ina & inb
    theta = np.ones(x.shape)
    h = 0.5 * dx
    ex, ey = (h, 0.0) if along_x else (0.0, h)
    for sel, sign in ((inb & ~ina, 1.0), (ina & ~inb, -1.0)):  # from the fluid node to the soft one
        if sel.any():
            xs, ys = x[sel], y[sel]
            theta[sel] = _crossing(boundary, xs - sign * ex, ys - sign * ey, xs + sign * ex, ys + sign * ey, dx)
    face["theta"][sl] = np.minimum(face["theta"][sl], theta)


def fill_shapes(shapes, arrays: CylinderArrays, mats, consts, state=None, reset=()) -> None:
    """Write the coefficients of every cell and face within reach of the ``shapes``.

    Mirrors :func:`materials.fill_box` (see the module docstring): per cell
    ``K = (nu / sum_m f_m / K_m) / nu_eff`` with ``nu`` the non-rigid fraction, per face
    ``b = alpha / (rho_mean / vol) / max(theta, theta_min)``, both pre-scaled by ``scale_k``, ``scale_b``.
    After a jump (``state`` given) the state follows the geometry as there: flux velocities scale
    with their aperture ``alpha_new / alpha_old``, pressure is zeroed at nodes inside or just
    released by a soft shape and re-seeded from the open neighbours at nodes a rigid one uncovers.

    Args:
        shapes: the :class:`scatter.Shapes` (its circumscribed circles lie in ``arrays``).
        arrays: their :class:`~scatter.fdtd.materials.CylinderArrays` (kinds, ``stiffness`` ``K_m``
            Pa and ``rho`` kg/m^3 of each interior; circumscribed circles set the boxes).
        mats, consts: as :func:`materials.fill_box` (``consts = (origin m, dx m, n, K0 Pa, rho0
            kg/m^3, scale_k, scale_b, sliver, theta_min)``).
        state: ``(p, vx, vy)`` to adjust, or None (a fresh grid).
        reset: boxes ``(j0, j1, i0, i1)`` of cells (the shapes' old ones) restored to the background
            first, with their faces.
    """
    origin, dx, n, k0, rho0, scale_k, scale_b, sliver, theta_min = consts
    kp, bx, by, phi, wx, wy, openx, openy = mats
    old = (kp.copy(), openx.copy(), openy.copy()) if state is not None else None
    for j0, j1, i0, i1 in (np.clip(box, 0, n) for box in reset):
        kp[j0:j1, i0:i1], phi[j0:j1, i0:i1] = scale_k * k0, 1.0
        for b_arr, w_arr, o_arr, sl in (
            (bx, wx, openx, np.s_[j0:j1, max(i0, 1) : min(i1 + 1, n)]),  # not the outer wall's faces
            (by, wy, openy, np.s_[max(j0, 1) : min(j1 + 1, n), i0:i1]),
        ):
            b_arr[sl], w_arr[sl], o_arr[sl] = scale_b / rho0, 1.0, 1.0
    s = _Sums(n)
    boxes = cylinder_boxes(arrays.cx, arrays.cy, arrays.r, origin, dx)
    centre = origin + (np.arange(n + 1) + 0.5) * dx  # node coordinates (one extra for the last faces)
    edge = origin + np.arange(n + 1) * dx  # face coordinates
    for m, poly in enumerate(shapes.polygons()):
        boundary, band = _Boundary(poly, dx), BAND_CELLS * dx
        j0, j1, i0, i1 = (int(v) for v in np.clip(boxes[m], 0, n))
        kind, rho = int(arrays.kind[m]), arrays.rho[m]
        xc, yc = np.meshgrid(centre[i0:i1], centre[j0:j1])
        _add_cells(s, boundary, kind, arrays.stiffness[m], k0, np.s_[j0:j1, i0:i1], xc, yc, dx)
        # the nodes at both ends of the faces: one column (row) more on each side
        d_row = d_col = None
        if kind == SOFT:
            d_row = boundary.signed_distance(
                *np.meshgrid(origin + (np.arange(i0 - 1, i1 + 1) + 0.5) * dx, yc[:, 0]), band
            )
            d_col = boundary.signed_distance(*np.meshgrid(xc[0], origin + (np.arange(j0 - 1, j1 + 1) + 0.5) * dx), band)
        if kind == PENETRABLE and rho == rho0:
            continue  # its faces keep b = 1 / rho0 (the arithmetic mean of equal densities), as circles'
        xf, yf = np.meshgrid(edge[i0 : i1 + 1], centre[j0:j1])
        ends = None if d_row is None else (d_row[:, :-1], d_row[:, 1:])
        _add_faces(s.faces[True], boundary, kind, rho, rho0, np.s_[j0:j1, i0 : i1 + 1], xf, yf, dx, True, ends)
        xf, yf = np.meshgrid(centre[i0:i1], edge[j0 : j1 + 1])
        ends = None if d_col is None else (d_col[:-1], d_col[1:])
        _add_faces(s.faces[False], boundary, kind, rho, rho0, np.s_[j0 : j1 + 1, i0:i1], xf, yf, dx, False, ends)
    _write_faces(s, bx, wx, openx, by, wy, openy, rho0, scale_b, theta_min)
    _write_cells(s, kp, phi, k0, scale_k, sliver)
    if state is not None:
        _follow(s, state, old, mats)


def _follow(s, state, old, mats) -> None:
    """The state after a jump of the geometry (the rules of :func:`materials._update_cell` and
    :func:`materials._update_face` with ``adjust``), from the old ``(kp, openx, openy)``."""
    p, vx, vy = state
    kp, openx, openy = mats[0], mats[6], mats[7]
    kp_old, ox_old, oy_old = old
    for v, o_new, o_old, f in ((vx, openx, ox_old, s.faces[True]), (vy, openy, oy_old, s.faces[False])):
        dead = (f["both_soft"] & f["mask"]) | (o_new <= TINY)
        scale = ~dead & (o_old > TINY) & (o_new != o_old)
        v[dead] = 0.0
        v[scale] *= o_new[scale] / o_old[scale]
    zero = s.soft_in | (s.soft_near & (kp_old == 0.0))
    seed = ~zero & (kp_old == 0.0) & (kp > 0.0)
    # in the row-major order of the circles' sweep (materials.fill_box, fill_band): a node seeds from
    # the neighbours open at that point of the sweep (those before it with their new coefficients
    # and pressure, those after it with their old ones), never from the stale pressure that a node
    # being uncovered kept from when it was covered
    n = kp.shape[0]
    zero_flat = zero.ravel()
    for flat in np.flatnonzero((zero | seed).ravel()):
        j, i = divmod(int(flat), n)
        if zero_flat[flat]:
            p[j, i] = 0.0
            continue
        acc, cnt = 0.0, 0
        for jj, ii in ((j, i + 1), (j, i - 1), (j + 1, i), (j - 1, i)):
            if 0 <= jj < n and 0 <= ii < n and ((kp if (jj, ii) < (j, i) else kp_old)[jj, ii] > 0.0):
                acc += float(p[jj, ii])
                cnt += 1
        p[j, i] = acc / cnt if cnt else 0.0


def _write_faces(s, bx, wx, openx, by, wy, openy, rho0, scale_b, theta_min):
    for along_x, (b_arr, w_arr, o_arr) in ((True, (bx, wx, openx)), (False, (by, wy, openy))):
        f = s.faces[along_x]
        sel = f["mask"]
        mass = f["mass"] + np.maximum(f["beta_f"], 0.0) * rho0
        open_ = np.maximum(f["open_"], 0.0)
        vol = f["vol"]
        dead = f["both_soft"] | (vol <= TINY) | (open_ <= TINY)
        with np.errstate(divide="ignore", invalid="ignore"):
            b = np.where(dead, 0.0, open_ / (mass / vol) / np.maximum(f["theta"], theta_min))
        b_arr[sel] = scale_b * b[sel]
        w_arr[sel] = f["w"][sel]
        o_arr[sel] = open_[sel]
        f["open_"] = open_


def _write_cells(s, kp, phi, k0, scale_k, sliver):
    sel = s.cells
    nu_f = np.maximum(s.nu_f, 0.0)
    comp = s.comp + nu_f / k0
    nonrigid = s.nonrigid + nu_f
    ox, oy = s.faces[True]["open_"], s.faces[False]["open_"]
    open_sum = ox[:, :-1] + ox[:, 1:] + oy[:-1, :] + oy[1:, :]
    nu_eff = np.where(s.has_rigid, np.maximum(nonrigid, sliver * open_sum), nonrigid)
    dead = s.soft_in | (nonrigid <= TINY)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(dead, 0.0, (nonrigid / comp) / nu_eff)
    kp[sel] = scale_k * k[sel]
    phi[sel] = nu_f[sel]
