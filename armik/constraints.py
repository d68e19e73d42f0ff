"""Posture constraints beyond a joint's own range: ranges that depend on another joint, and a body the
arm must keep out of. The model carries them (MJCF custom fields), so an arm rebuilt from its XML
elsewhere has them too; both IK loops, `Arm.random_q` and mink's adapter enforce the same ones.

Coupled ranges. `<custom><numeric name="armik_range:JOINT:DRIVER" data="offset x… low… high…"/>`
bounds the quantity q[JOINT] + offset·q[DRIVER] between piecewise-linear functions of q[DRIVER]:
low(x) and high(x) interpolated between the breakpoints x (rad, ascending; held at the ends). The
human arm's shoulder uses two (`armik.anthropometry.SHOULDER_TWIST_DEG`, `SHOULDER_ELEVATION_DEG`):
the humeral twist (plane of elevation + axial rotation) and the elevation, each as a function of
the plane of elevation. The IK treats a coupled range like a joint's own (`range_bounds`: the
bounds at the current posture), so a joint pressed against it is dropped from the step as a
pinned joint is, and `clip_posture` puts a posture back inside.

Body. `<custom><text name="armik_body" data="GEOM GEOM …"/>` names the geoms the arm must keep
`armik_body_margin` (m, a numeric field) away from: every geom the arm's joints move is paired with
each of them, except pairs closer than the margin already with the arm at its reference posture
(the upper arm touches the shoulder it hangs from). Distances are MuJoCo's (`mj_geomDistance`), after
a box test that skips pairs farther apart than the margin (`next_near`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from armik.errors import ArmikError
from armik.ik.methods.linalg import gram, jt, sym_solve
from armik.ik.rules import inline, leaf, njit

RANGE_PREFIX, BODY_TEXT, MARGIN_NUMERIC = "armik_range:", "armik_body", "armik_body_margin"
_OBJ_GEOM, _OBJ_JOINT = mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_JOINT


@dataclass(frozen=True)
class CoupledRange:
    """low(x) ≤ q[joint] + offset·x ≤ high(x), x = q[driver]; x, low, high in rad at the breakpoints."""

    joint: str
    driver: str
    offset: float
    x: tuple[float, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]

    def field(self) -> tuple[str, list[float]]:
        """The MJCF custom numeric field (name, data) that carries this range."""
        return f"{RANGE_PREFIX}{self.joint}:{self.driver}", [self.offset, *self.x, *self.low, *self.high]


def add_to_spec(spec: mujoco.MjSpec, ranges: Sequence[CoupledRange], body: Sequence[str], margin: float) -> None:
    """Write coupled ranges and the body to keep out of into a model specification.

    Args:
        spec: the model specification (changed in place).
        ranges: the coupled ranges, drivers before the joints they bound.
        body: names of the geoms the arm must keep away from.
        margin: the clearance the IK keeps from them (m).
    """
    for r in ranges:
        name, data = r.field()
        spec.add_numeric(name=name, data=data)
    if body:
        spec.add_text(name=BODY_TEXT, data=" ".join(body))
        spec.add_numeric(name=MARGIN_NUMERIC, data=[margin])


def remove_from_spec(spec: mujoco.MjSpec) -> mujoco.MjSpec:
    """Take armik's coupled ranges and body out of a model specification (in place): the same arm with
    only its joints' own ranges, for a comparison (`armik bench`'s constraints section).

    Args:
        spec: the model specification.
    Returns:
        The same specification.
    """
    for field in (*spec.numerics, *spec.texts):
        if field.name.startswith(RANGE_PREFIX) or field.name in (BODY_TEXT, MARGIN_NUMERIC):
            spec.delete(field)
    return spec


def _custom_numeric(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    out = {}
    for i in range(model.nnumeric):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_NUMERIC, i) or ""
        adr, size = model.numeric_adr[i], model.numeric_size[i]
        out[name] = np.array(model.numeric_data[adr:adr + size])
    return out


def _range_table(model: mujoco.MjModel, joint_names: Sequence[str], numeric: dict[str, np.ndarray]) -> np.ndarray:
    """The coupled ranges among the arm's joints as the loops' flat table: per range [joint index, driver
    index, K, x (K), low (K), high (K)], bounds on q[joint] itself (rad)."""
    rows: list[float] = []
    for name, data in numeric.items():
        if not name.startswith(RANGE_PREFIX):
            continue
        joint, _, driver = name[len(RANGE_PREFIX):].partition(":")
        if (data.size - 1) % 3 or data.size < 4:
            raise ArmikError(f"custom field {name!r} needs offset and K breakpoints, lows and highs (1 + 3K values)")
        k = (data.size - 1) // 3
        x, low, high = data[1:1 + k], data[1 + k:1 + 2 * k], data[1 + 2 * k:]
        if np.any(np.diff(x) <= 0) or np.any(low > high):
            raise ArmikError(f"custom field {name!r}: breakpoints must ascend and low <= high")
        if joint not in joint_names or driver not in joint_names:
            continue  # a range on a joint the IK does not move: the model's business, not the IK's
        rows += [joint_names.index(joint), joint_names.index(driver), k, *x, *(low - data[0] * x),
                 *(high - data[0] * x)]
    return np.array(rows, dtype=float)


@leaf
def _segment(p, xs):
    """The index i of the breakpoint segment [xs[i-1], xs[i]] that holds p, or -1 beyond the ends."""
    k = xs.size
    if p <= xs[0] or p >= xs[k - 1]:
        return -1
    i = 1
    while xs[i] < p:
        i += 1
    return i


@leaf
def _interp(p, xs, ys):
    """ys interpolated at p between the ascending breakpoints xs, held at the ends."""
    i = _segment(p, xs)
    if i < 0:
        return ys[0] if p <= xs[0] else ys[xs.size - 1]
    t = (p - xs[i - 1]) / (xs[i] - xs[i - 1])
    return ys[i - 1] + t * (ys[i] - ys[i - 1])


@leaf
def range_bounds(q, lo, hi, table, lo_out, hi_out):
    """lo_out, hi_out (rad) = the joints' bounds at posture q: their own (lo, hi) narrowed by the coupled
    ranges of `table` evaluated at q's drivers (a driver's bound is taken at q, as it stands)."""
    for i in range(q.size):
        lo_out[i], hi_out[i] = lo[i], hi[i]
    k = 0
    while k < table.size:
        j, d, K = int(table[k]), int(table[k + 1]), int(table[k + 2])
        xs = table[k + 3:k + 3 + K]
        low = _interp(q[d], xs, table[k + 3 + K:k + 3 + 2 * K])
        high = _interp(q[d], xs, table[k + 3 + 2 * K:k + 3 + 3 * K])
        lo_out[j] = max(lo_out[j], low)
        hi_out[j] = max(min(hi_out[j], high), lo_out[j])
        k += 3 + 3 * K


@leaf
def _slope(p, xs, ys):
    """The slope of `_interp`'s segment at p (0 beyond the ends, where it holds)."""
    i = _segment(p, xs)
    return 0.0 if i < 0 else (ys[i] - ys[i - 1]) / (xs[i] - xs[i - 1])


@njit
def reduced_gradient(J, e, q, lo, hi, table, out):
    """out (n,) = Jᵀe (m²/rad: the joint motion that lowers the error fastest), with each joint pressed
    against a coupled range's bound carried by its driver: at its bound H(q_d) it moves with the driver
    (slope H′), so the driver's component gains H′ times the joint's and the joint's own is dropped.
    What is left is the gradient the coupled ranges let the arm follow, for `rules.stationary` (a joint
    at its own range is left to it). lo, hi: the bounds at q (`range_bounds`); table: as there."""
    m, n = J.shape
    for j in range(n):
        g = 0.0
        for r in range(m):
            g += J[r, j] * e[r]
        out[j] = g
    starts, count, k = np.empty(table.size // 4 + 1, dtype=np.int64), 0, 0
    while k < table.size:
        starts[count], count = k, count + 1
        k += 3 + 3 * int(table[k + 2])
    for i in range(count - 1, -1, -1):  # last first: a coupled driver passes its share on to its own
        k = starts[i]
        j, d, K = int(table[k]), int(table[k + 1]), int(table[k + 2])
        xs, lows, highs = table[k + 3:k + 3 + K], table[k + 3 + K:k + 3 + 2 * K], table[k + 3 + 2 * K:k + 3 + 3 * K]
        if out[j] > 0.0 and q[j] >= hi[j] - 1e-12 and _interp(q[d], xs, highs) <= hi[j] + 1e-12:
            out[d] += _slope(q[d], xs, highs) * out[j]
            out[j] = 0.0
        elif out[j] < 0.0 and q[j] <= lo[j] + 1e-12 and _interp(q[d], xs, lows) >= lo[j] - 1e-12:
            out[d] += _slope(q[d], xs, lows) * out[j]
            out[j] = 0.0


@leaf
def clip_posture(q, lo, hi, table, out):
    """out = q clipped into the joints' ranges, then each coupled joint into its range at its driver's
    clipped value (in the table's order, drivers first)."""
    for i in range(q.size):
        out[i] = min(max(q[i], lo[i]), hi[i])
    k = 0
    while k < table.size:
        j, d, K = int(table[k]), int(table[k + 1]), int(table[k + 2])
        xs = table[k + 3:k + 3 + K]
        low = max(lo[j], _interp(out[d], xs, table[k + 3 + K:k + 3 + 2 * K]))
        high = max(min(hi[j], _interp(out[d], xs, table[k + 3 + 2 * K:k + 3 + 3 * K])), low)
        out[j] = min(max(out[j], low), high)
        k += 3 + 3 * K


def within_ranges(Q: np.ndarray, lo: np.ndarray, hi: np.ndarray, table: np.ndarray, slack: float = 1e-12) -> np.ndarray:
    """Which postures of Q (N, n) rad satisfy every joint range and coupled range (within `slack` rad).

    Returns:
        (N,) bool.
    """
    Q = np.atleast_2d(Q)
    ok = np.empty(len(Q), dtype=bool)
    low, high = np.empty(Q.shape[1]), np.empty(Q.shape[1])
    for i, q in enumerate(Q):
        range_bounds(q, lo, hi, table, low, high)
        ok[i] = bool(np.all(q >= low - slack) and np.all(q <= high + slack))
    return ok


class Constraints:
    """An arm's posture constraints: its coupled ranges (`table`) and body pairs (`pairs`, `margin`;
    `shapes`: the model's `geom_shapes`).

    Args:
        model: the compiled model (with its custom fields).
        joint_names: the IK's joints, in order.
        moved_bodies: ids of the bodies the IK's joints move (their geoms are the arm's).
    """

    def __init__(self, model: mujoco.MjModel, joint_names: Sequence[str], moved_bodies: Sequence[int]):
        numeric = _custom_numeric(model)
        self.table = _range_table(model, list(joint_names), numeric)
        self.margin = float(numeric.get(MARGIN_NUMERIC, np.zeros(1))[0]) if MARGIN_NUMERIC in numeric else 0.0
        self.pairs = _body_pairs(model, set(moved_bodies), self.margin)
        self.shapes = geom_shapes(model)

    @property
    def coupled(self) -> bool:
        """Whether there are coupled ranges."""
        return self.table.size > 0

    @property
    def has_body(self) -> bool:
        """Whether there is a body to keep out of."""
        return len(self.pairs) > 0


def _body_geoms(model: mujoco.MjModel) -> list[int]:
    tid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXT, BODY_TEXT)
    if tid < 0:
        return []
    adr, size = model.text_adr[tid], model.text_size[tid]
    names = bytes(model.text_data[adr:adr + size]).split(b"\0")[0].decode().split()
    ids = [mujoco.mj_name2id(model, _OBJ_GEOM, n) for n in names]
    missing = [n for n, i in zip(names, ids, strict=True) if i < 0]
    if missing:
        raise ArmikError(f"custom text {BODY_TEXT!r} names geoms the model does not have: {', '.join(missing)}")
    return ids


def _body_pairs(model: mujoco.MjModel, moved: set[int], margin: float) -> np.ndarray:
    """(P, 2) geom ids: (arm geom, body geom), leaving out pairs within the margin at qpos0."""
    body = _body_geoms(model)
    if not body:
        return np.zeros((0, 2), dtype=np.int64)
    arm = [g for g in range(model.ngeom) if model.geom_bodyid[g] in moved and g not in body]
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    fromto = np.zeros(6)
    pairs = [(a, b) for a in arm for b in body
             if mujoco.mj_geomDistance(model, data, a, b, margin + 1.0, fromto) >= margin]
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


_SPHERE, _CAPSULE, _ELLIPSOID = int(mujoco.mjtGeom.mjGEOM_SPHERE), int(mujoco.mjtGeom.mjGEOM_CAPSULE), \
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)


def geom_shapes(model: mujoco.MjModel) -> np.ndarray:
    """(5·ngeom,) per geom: its bounding radius (`geom_rbound`, m), type and `geom_size` (m), flat: what
    `next_near` reads."""
    return np.column_stack([model.geom_rbound, model.geom_type, model.geom_size]).astype(float).reshape(-1)


@leaf
def next_near(pairs, stride, start, count, xpos, xmat, aabb, shape, reach):
    """The broad phase: the first pair p, start ≤ p < count, whose geoms a = pairs[stride·p] and
    b = pairs[stride·p + 1] may come within `reach` (m): their bounding spheres (`geom_rbound` about
    geom_xpos), the world-aligned boxes around their local boxes (`geom_aabb`: centre, half sizes; placed
    by geom_xmat) and, against an ellipsoid, `ellipsoid_gap` all say so; `count` if there is none. A pair
    passed over is farther apart than reach: no distance needed. xpos (3·ngeom,), xmat (9·ngeom,), aabb
    (6·ngeom,): the model's and data's arrays, flat; shape: `geom_shapes`. The spheres part most pairs, so
    one call walks them (a call per pair, passing these arrays, cost several times the test)."""
    for p in range(start, count):
        a, b = pairs[stride * p], pairs[stride * p + 1]
        d2 = 0.0
        for k in range(3):
            d2 += (xpos[3 * a + k] - xpos[3 * b + k]) ** 2
        apart = shape[5 * a] + shape[5 * b] + reach
        if d2 <= apart * apart and _boxes_overlap(a, b, xpos, xmat, aabb, shape, reach):
            return p
    return count


@leaf
def _boxes_overlap(a, b, xpos, xmat, aabb, shape, reach):
    """`next_near` past the bounding spheres: the boxes, then an ellipsoid's gap."""
    for k in range(3):
        ca, cb, ha, hb = xpos[3 * a + k], xpos[3 * b + k], 0.0, 0.0
        for i in range(3):
            ca += xmat[9 * a + 3 * k + i] * aabb[6 * a + i]
            cb += xmat[9 * b + 3 * k + i] * aabb[6 * b + i]
            ha += abs(xmat[9 * a + 3 * k + i]) * aabb[6 * a + 3 + i]
            hb += abs(xmat[9 * b + 3 * k + i]) * aabb[6 * b + 3 + i]
        if abs(ca - cb) > ha + hb + reach:
            return False
    if shape[5 * b + 1] == _ELLIPSOID:
        return ellipsoid_gap(b, a, xpos, xmat, shape) <= reach
    if shape[5 * a + 1] == _ELLIPSOID:
        return ellipsoid_gap(a, b, xpos, xmat, shape) <= reach
    if _round(shape[5 * a + 1]) and _round(shape[5 * b + 1]):
        return segments_gap(a, b, xpos, xmat, shape) <= reach + 1e-9  # exact: only rounding to allow for
    return True


@leaf
def _round(kind):
    return kind == _CAPSULE or kind == _SPHERE


@leaf
def segments_gap(a, b, xpos, xmat, shape):
    """The distance (m) between two capsules or spheres: between their axis segments (a sphere's is a
    point), less both radii (negative where they overlap). The closed form of Ericson, Real-Time
    Collision Detection (2005), 5.1.9: segments P1 + s·d1 and P2 + t·d2, s, t in [0, 1]."""
    ha = shape[5 * a + 3] if shape[5 * a + 1] == _CAPSULE else 0.0
    hb = shape[5 * b + 3] if shape[5 * b + 1] == _CAPSULE else 0.0
    A, E, F, Cc, B = 0.0, 0.0, 0.0, 0.0, 0.0  # d1·d1, d2·d2, d2·r, d1·r, d1·d2 with r = P1 − P2
    for k in range(3):
        d1, d2 = 2.0 * ha * xmat[9 * a + 3 * k + 2], 2.0 * hb * xmat[9 * b + 3 * k + 2]
        r = (xpos[3 * a + k] - ha * xmat[9 * a + 3 * k + 2]) - (xpos[3 * b + k] - hb * xmat[9 * b + 3 * k + 2])
        A, E, F, Cc, B = A + d1 * d1, E + d2 * d2, F + d2 * r, Cc + d1 * r, B + d1 * d2
    s, t = 0.0, 0.0
    if A > 1e-18 and E <= 1e-18:
        s = min(max(-Cc / A, 0.0), 1.0)
    elif A <= 1e-18 and E > 1e-18:
        t = min(max(F / E, 0.0), 1.0)
    elif A > 1e-18:
        denom = A * E - B * B
        s = min(max((B * F - Cc * E) / denom, 0.0), 1.0) if denom > 0.0 else 0.0
        t = (B * s + F) / E
        if t < 0.0:
            t, s = 0.0, min(max(-Cc / A, 0.0), 1.0)
        elif t > 1.0:
            t, s = 1.0, min(max((B - Cc) / A, 0.0), 1.0)
    d2sum = 0.0
    for k in range(3):
        za, zb = xmat[9 * a + 3 * k + 2], xmat[9 * b + 3 * k + 2]
        w = (xpos[3 * a + k] + (2.0 * s - 1.0) * ha * za) - (xpos[3 * b + k] + (2.0 * t - 1.0) * hb * zb)
        d2sum += w * w
    return math.sqrt(d2sum) - shape[5 * a + 2] - shape[5 * b + 2]


@inline
def _scaled_axis(j, e, g, h, ax, xpos, xmat, shape):
    """Axis j of u at the two ends of g's segment (half-length h m along g's local axis ax), in ellipsoid
    e's frame over its semi-axis: (u0_j, du_j)."""
    s0, s1 = 0.0, 0.0
    for i in range(3):
        rel = xpos[3 * g + i] - xpos[3 * e + i]
        s0 += xmat[9 * e + 3 * i + j] * (rel - h * xmat[9 * g + 3 * i + ax])
        s1 += xmat[9 * e + 3 * i + j] * (rel + h * xmat[9 * g + 3 * i + ax])
    size = shape[5 * e + 2 + j]
    return s0 / size, (s1 - s0) / size


@inline
def _enclosing_capsule(g, shape):
    """(radius m, half-length m, local axis) of a capsule that holds ellipsoid g: along its longest
    semi-axis c, of radius r, the larger of the other two, and half-length c − r. A point of the
    ellipsoid at height z along that axis lies within r·√(1 − z²/c²) ≤ r of it, and for |z| > c − r
    within r of the segment's end, since (|z| − c + r)² ≤ r²z²/c² there. Tighter than its bounding
    sphere (radius c): with that sphere the forearm's muscle (semi-axes 4, 4 and 10 cm) passed the broad
    phase against the chest at 3 % of the postures along the human arm's solves, and it never came within
    reach of it."""
    sx, sy, sz = shape[5 * g + 2], shape[5 * g + 3], shape[5 * g + 4]
    if sz >= sx and sz >= sy:
        return max(sx, sy), sz - max(sx, sy), 2
    if sy >= sx:
        return max(sx, sz), sy - max(sx, sz), 1
    return max(sy, sz), sx - max(sy, sz), 0


@leaf
def ellipsoid_gap(e, g, xpos, xmat, shape):
    """A lower bound (m) on the distance between ellipsoid geom e and geom g, the larger of two. In the
    ellipsoid's frame scaled by its semi-axes it is the unit sphere, and the scaling stretches no
    distance by more than 1 / (least semi-axis): the distance from a point at scaled radius ρ is ≥
    least semi-axis × (ρ − 1). And the ellipsoid lies behind its tangent plane at the radial projection
    of g's nearest scaled point (normal n, support h = ‖S n‖): every point p is ≥ n·p − h away, least at
    an end of g's segment. g is its segment and radius: a capsule's own, a sphere's centre, the capsule
    that holds an ellipsoid (`_enclosing_capsule`), or else its centre and bounding sphere."""
    kind, r, h, ax = shape[5 * g + 1], shape[5 * g], 0.0, 2
    if kind == _CAPSULE or kind == _SPHERE:
        r = shape[5 * g + 2]
        h = shape[5 * g + 3] if kind == _CAPSULE else 0.0
    elif kind == _ELLIPSOID:
        r, h, ax = _enclosing_capsule(g, shape)
    # u = diag(1/size) Rᵀ (p − c) at the segment's ends p = centre ∓ h·axis_g: u0 and du = u1 − u0 per axis
    # (scalars, not arrays: this runs for most pairs the bounding spheres pass, and an allocation costs more)
    u0x, dux = _scaled_axis(0, e, g, h, ax, xpos, xmat, shape)
    u0y, duy = _scaled_axis(1, e, g, h, ax, xpos, xmat, shape)
    u0z, duz = _scaled_axis(2, e, g, h, ax, xpos, xmat, shape)
    ud, dd, uu = u0x * dux + u0y * duy + u0z * duz, dux * dux + duy * duy + duz * duz, u0x * u0x + u0y * u0y + u0z * u0z
    t = min(max(-ud / dd, 0.0), 1.0) if dd > 0.0 else 0.0
    rho = math.sqrt(max(uu + 2.0 * t * ud + t * t * dd, 0.0))  # ‖u0 + t·du‖
    sx, sy, sz = shape[5 * e + 2], shape[5 * e + 3], shape[5 * e + 4]
    gap = min(sx, sy, sz) * (rho - 1.0) - r
    # n ∝ S⁻¹ u at t (the gradient there); ends p = S u in the frame
    nx, ny, nz = (u0x + t * dux) / sx, (u0y + t * duy) / sy, (u0z + t * duz) / sz
    nn, ns = nx * nx + ny * ny + nz * nz, (sx * nx) ** 2 + (sy * ny) ** 2 + (sz * nz) ** 2
    p0 = nx * sx * u0x + ny * sy * u0y + nz * sz * u0z
    p1 = nx * sx * (u0x + dux) + ny * sy * (u0y + duy) + nz * sz * (u0z + duz)
    if nn > 0.0:
        gap = max(gap, (min(p0, p1) - math.sqrt(ns)) / math.sqrt(nn) - r)
    return gap


def overlapping(model: mujoco.MjModel, data: mujoco.MjData, pairs: np.ndarray, reach: float,
                shapes: np.ndarray) -> np.ndarray:
    """`next_near` over every pair: which pairs may come within reach (m); shapes: `geom_shapes(model)`.

    Returns:
        (P,) bool.
    """
    out = np.empty(len(pairs), dtype=np.bool_)
    flat = np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1)  # (a, b) per pair, one after another
    _overlapping(flat, data.geom_xpos.reshape(-1), data.geom_xmat.reshape(-1), model.geom_aabb.reshape(-1),
                 shapes, reach, out)
    return out


@njit
def _overlapping(pairs, xpos, xmat, aabb, shape, reach, out):
    out[:] = False
    count = out.size
    p = next_near(pairs, 2, 0, count, xpos, xmat, aabb, shape, reach)
    while p < count:
        out[p] = True
        p = next_near(pairs, 2, p + 1, count, xpos, xmat, aabb, shape, reach)


def clearance(model: mujoco.MjModel, data: mujoco.MjData, pairs: np.ndarray, reach: float, shapes: np.ndarray,
              fromto: np.ndarray | None = None, limit: float = -math.inf) -> tuple[float, int]:
    """The least distance (m) over the pairs at the posture in data (kinematics done), looking no
    farther than `reach` (m; farther pairs count as `reach`), and which pair it is (-1 if none is nearer).

    Args:
        model, data: the model and its data after `mj_kinematics`.
        pairs: (P, 2) geom ids; reach: how far to look (m); shapes: `geom_shapes(model)`; fromto: (6,)
            out, the nearest points (arm side first) of the least pair.
        limit: stop at the first pair found nearer than this (m, `clear_limit`; `certainly_nearer` before
            any of MuJoCo's distances): the distance returned is then below it, not always the least,
            and `fromto` is not filled if the bound decided (-inf: look at every pair).
    Returns:
        (distance m, pair index).
    """
    best, which = reach, -1
    ft = np.zeros(6) if fromto is None else fromto
    scratch = np.zeros(6)
    near = np.flatnonzero(overlapping(model, data, pairs, reach, shapes))
    if limit > -math.inf and near.size:
        xpos, xmat = data.geom_xpos.reshape(-1), data.geom_xmat.reshape(-1)
        flat = np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1)
        p = certainly_nearer(flat, 2, near.astype(float), near.size, xpos, xmat, shapes, limit)
        if p >= 0:
            return distance_bound(flat[2 * p], flat[2 * p + 1], xpos, xmat, shapes), p
    for p in near:
        a, b = pairs[p]
        dist = mujoco.mj_geomDistance(model, data, int(a), int(b), reach, scratch)
        if dist < best:
            best, which = dist, int(p)
            ft[:] = scratch
        if dist < limit:
            break
    return best, which


def degrees_table(ranges: Sequence[CoupledRange]) -> list[tuple[str, str, float, float, float]]:
    """The ranges as rows (joint, driver, x deg, low deg, high deg), for tables and docs."""
    return [(r.joint, r.driver, math.degrees(x), math.degrees(lo), math.degrees(hi))
            for r in ranges for x, lo, hi in zip(r.x, r.low, r.high, strict=True)]


BODY_ZONE_M = 0.01
"""How far beyond the margin (m) a pair starts to shape the step (`keep_clear`); nearer pairs are rows of G."""


BODY_BUFFER_M = 1e-3
"""How far beyond the margin (m) `keep_clear` aims: a step along the body's surface, tangent to first order,
curves into it by its second order; aiming this far out lets such steps pass the line search whole (without
it the arm crawls along the body in halved steps)."""


BODY_METRIC_M = 0.05
"""The damping (m) of the metric in which `keep_clear` bends a step: JᵀJ + BODY_METRIC_M²·I."""


@njit
def keep_clear(dq, G, d, count, margin, J):
    """Bend the step dq (rad) so that, to first order, every near pair keeps the margin (aiming
    `BODY_BUFFER_M` beyond it): d_k + G_k·dq ≥ margin for k < count, with G_k = ∂d_k/∂q (m/rad) and d_k
    (m) the pair's distance. Each violated row moves dq just enough along w_k = H⁻¹G_kᵀ, H = JᵀJ + μ²I
    (μ = `BODY_METRIC_M`; J the task Jacobian): the least change of dq in the damped task metric, so
    the hand keeps as much of the step as the body allows, the arm moving out of the way in the null
    space where it can (a Euclidean projection, w_k = G_kᵀ, gives up task progress and the arm crawls
    along the body). Two sweeps over the rows: a pair's fix can disturb another's; an arm already
    inside the margin is pushed out. The line search then accepts only postures that keep it
    (`clear_enough`). Like mink's CollisionAvoidanceLimit, in the step rather than in a QP."""
    m, n = J.shape
    free, A, Jg, y = np.ones(n, dtype=np.bool_), np.empty((m, m)), np.empty(m), np.empty(m)
    gram(J, m, free, A)
    w = np.empty((count, n))  # w_k ∝ H⁻¹G_kᵀ = (G_kᵀ − Jᵀ(JJᵀ + μ²I)⁻¹J G_kᵀ) / μ²: an m×m solve, not n×n
    for k in range(count):
        for r in range(m):
            Jg[r] = 0.0
            for j in range(n):
                Jg[r] += J[r, j] * G[k, j]
        if sym_solve(A, m, Jg, BODY_METRIC_M * BODY_METRIC_M, math.inf, y):
            jt(J, m, free, y, w[k])
        else:
            w[k] = 0.0  # (not positive definite: cannot happen with μ > 0) the Euclidean projection
        for j in range(n):
            w[k, j] = G[k, j] - w[k, j]
    for _ in range(2):
        for k in range(count):
            s, gw = 0.0, 0.0
            for j in range(n):
                s += G[k, j] * dq[j]
                gw += G[k, j] * w[k, j]
            need = margin + BODY_BUFFER_M - d[k]
            if s < need and gw > 0.0:
                f = (need - s) / gw
                for j in range(n):
                    dq[j] += f * w[k, j]


@leaf
def clear_limit(clear_now, margin):
    """The least distance (m) a trial posture may have, from one whose least distance is clear_now (m):
    it keeps the margin, or (from inside it) does not go deeper (`clear_enough`)."""
    return min(margin, clear_now) - 1e-12


@leaf
def clear_enough(clear_try, clear_now, margin):
    """Whether a trial posture with least distance clear_try (m) may be accepted from one with clear_now
    (`clear_limit`)."""
    return clear_try >= clear_limit(clear_now, margin)


CERTAIN_M = 1e-5
"""How far (m) below a limit a pair's upper bound (`distance_bound`) must be for the pair to count as
nearer without MuJoCo's distance: far more than mj_geomDistance's own error (its convex solver's
tolerance is 1e-6 of the geoms' size)."""


@leaf
def certainly_nearer(pairs, stride, which, count, xpos, xmat, shape, limit):
    """The first of the pairs `which[:count]` (indices into pairs, stride as `next_near`) whose distance
    is certainly below `limit` m (`distance_bound` under it by `CERTAIN_M`), or -1: a trial posture that
    has one is refused whatever MuJoCo's distances of the others, and those need not be computed (for a
    pair inside the body, mj_geomDistance's penetration depth costs tens of times its distance)."""
    for i in range(count):
        p = int(which[i])
        if distance_bound(pairs[stride * p], pairs[stride * p + 1], xpos, xmat, shape) < limit - CERTAIN_M:
            return p
    return -1


@leaf
def distance_bound(a, b, xpos, xmat, shape):
    """An upper bound (m) on the distance between geoms a and b (negative: they overlap at least that
    deep), inf where there is none to hand: between capsules and spheres the distance itself
    (`segments_gap`); against an ellipsoid `_ellipsoid_bound`."""
    ka, kb = shape[5 * a + 1], shape[5 * b + 1]
    if _round(ka) and _round(kb):
        return segments_gap(a, b, xpos, xmat, shape) + 1e-9  # rounding
    if kb == _ELLIPSOID and (_round(ka) or ka == _ELLIPSOID):
        return _ellipsoid_bound(b, a, xpos, xmat, shape)
    if ka == _ELLIPSOID and _round(kb):
        return _ellipsoid_bound(a, b, xpos, xmat, shape)
    return math.inf


@leaf
def _ellipsoid_bound(e, g, xpos, xmat, shape):
    """An upper bound (m) on the distance between ellipsoid e and geom g (a capsule, sphere or ellipsoid),
    from a ball inside g: about the point of its segment nearest e's centre in e's frame scaled by its
    semi-axes (where `ellipsoid_gap` looks), of g's radius (an ellipsoid's least semi-axis, about its
    centre). A ball centre inside e (scaled radius ρ ≤ 1) overlaps e by at least the radius; one outside
    is |p|(1 − 1/ρ) from p/ρ, a point of e's surface."""
    kind, h = shape[5 * g + 1], 0.0
    r = min(shape[5 * g + 2], shape[5 * g + 3], shape[5 * g + 4]) if kind == _ELLIPSOID else shape[5 * g + 2]
    if kind == _CAPSULE:
        h = shape[5 * g + 3]
    u0x, dux = _scaled_axis(0, e, g, h, 2, xpos, xmat, shape)
    u0y, duy = _scaled_axis(1, e, g, h, 2, xpos, xmat, shape)
    u0z, duz = _scaled_axis(2, e, g, h, 2, xpos, xmat, shape)
    ud, dd = u0x * dux + u0y * duy + u0z * duz, dux * dux + duy * duy + duz * duz
    t = min(max(-ud / dd, 0.0), 1.0) if dd > 0.0 else 0.0
    ux, uy, uz = u0x + t * dux, u0y + t * duy, u0z + t * duz
    rho = math.sqrt(ux * ux + uy * uy + uz * uz)
    if rho <= 1.0:
        return -r
    sx, sy, sz = shape[5 * e + 2], shape[5 * e + 3], shape[5 * e + 4]
    return math.sqrt((sx * ux) ** 2 + (sy * uy) ** 2 + (sz * uz) ** 2) * (1.0 - 1.0 / rho) - r


@leaf
def pair_normal(fromto, dist, out):
    """out (3,) = the unit direction in which moving the arm's nearest point increases the pair's
    distance dist (m), from `mj_geomDistance`'s nearest points fromto (arm side first); False where
    they coincide (no direction)."""
    norm = 0.0
    for k in range(3):
        out[k] = fromto[k] - fromto[3 + k]
        norm += out[k] * out[k]
    norm = math.sqrt(norm)
    if norm < 1e-12:
        return False
    s = 1.0 / norm if dist >= 0 else -1.0 / norm
    for k in range(3):
        out[k] *= s
    return True


@leaf
def distance_gradient(normal, jacp, nv, dofs, out):
    """out (n,) m/rad = normal · (the nearest point's Jacobian) over the IK's dofs: how the pair's distance
    changes with each joint. jacp: `mj_jac`'s (3, nv) position Jacobian, flat."""
    for j in range(dofs.size):
        out[j] = normal[0] * jacp[dofs[j]] + normal[1] * jacp[nv + dofs[j]] + normal[2] * jacp[2 * nv + dofs[j]]


def describe(model: mujoco.MjModel) -> list[str]:
    """The model's posture constraints as lines of text (degrees), for `armik models`.

    Returns:
        One line per coupled range ("q[j] + offset·q[d] within low..high deg over d = ...") and one for
        the body, if any.
    """
    lines = []
    numeric = _custom_numeric(model)
    for name, data in numeric.items():
        if not name.startswith(RANGE_PREFIX):
            continue
        joint, _, driver = name[len(RANGE_PREFIX):].partition(":")
        k = (data.size - 1) // 3
        x, low, high = (np.degrees(data[1 + i * k:1 + (i + 1) * k]) for i in range(3))
        what = joint if data[0] == 0 else f"{driver} + {joint}" if data[0] == 1 else f"{joint} + {data[0]:g}·{driver}"
        points = ", ".join(f"{a:.0f}: {lo:.0f}..{hi:.0f}" for a, lo, hi in zip(x, low, high, strict=True))
        lines.append(f"{what} by {driver} (deg, {driver}: low..high): {points}")
    body = _body_geoms(model)
    if body:
        margin = float(numeric[MARGIN_NUMERIC][0]) if MARGIN_NUMERIC in numeric else 0.0
        names = ", ".join(mujoco.mj_id2name(model, _OBJ_GEOM, g) or str(g) for g in body)
        lines.append(f"keeps {1e3 * margin:.0f} mm from the body: {names}")
    return lines
