"""The benchmark scenes (docs/benchmark.md: geometries, parallax mappings, lighting, shaders): the
geometry modules
(stdlib/geometry/*.shd) against hand-computed points and an independent numpy model, their
frames, hit indicators and coverage; the parallax mappings (stdlib/parallax/*.shd) and their
analytic slopes; the seven base shaders (examples/*.shd) against numpy transcriptions of §6/§7
and the "looks" of §13; and the totality of all 63 programs over the whole test box."""
from __future__ import annotations

import math
import re
import zlib
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from shd_lang.compile import compile_source
from shd_lang.interp import evaluate
from shd_lang.scene import GEOMETRIES, PARALLAX, Scene, compile_scene
from slices import scene_params

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.xdist_group("scenes")  # one worker: its compiled programs are cached
EXAMPLES = ROOT / "examples"
SHADERS = ("bricks", "checkerboard", "circles", "color_circles", "fire", "quadratic_sine",
           "zigzag")
W, H = 480.0, 320.0
TIMES = (0.0, 0.5, 1.0)
PATHS = (1.0, 2.0)


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=0)


def dot(a, b):
    return np.sum(a * b, axis=0)


def cross(a, b):
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


# ---------------------------------------------------------------------------------------------
# Geometry programs: main(x, y, t, path) returning one quantity of the surface record.

_RECORD = """
    bool hit = surface_hit(x, y, t, path);
    vec3 P = surface_position(x, y, t, path);
    vec2 uv = surface_uv(x, y, t, path);
    vec3 N = surface_normal(x, y, t, path);
    vec3 T = surface_tangent(x, y, t, path);
    vec3 B = surface_binormal(x, y, t, path);
    vec3 V = surface_viewer(x, y, t, path);
    vec3 L = surface_light(x, y, t, path);
    vec3 Ts = dual_tangent(T, B, N);
    vec3 Bs = dual_binormal(T, B, N);
    float J = frame_jacobian(T, B, N);
"""


@lru_cache(maxsize=None)
def geometry_program(geom: str, rtype: str, expr: str):
    src = (f'import "geometry/{geom}";\nimport "frame";\n'
           f"{rtype} main(float x, float y, float t, float path) {{{_RECORD}"
           f"    return {expr};\n}}\n")
    return compile_source(src, f"<{geom}: {expr}>")


def surface(geom: str, x, y, t, path) -> dict[str, np.ndarray]:
    """The surface record at points (arrays broadcast), each quantity (lanes, n)."""
    x, y, t, path = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, t, path)))
    inputs = {"x": x.ravel(), "y": y.ravel(), "t": t.ravel(), "path": path.ravel()}
    out = {}
    for name, rtype, expr in (("hit", "float", "float(hit)"), ("P", "vec3", "P"),
                              ("uv", "vec2", "uv"), ("N", "vec3", "N"), ("T", "vec3", "T"),
                              ("B", "vec3", "B"), ("V", "vec3", "V"), ("L", "vec3", "L"),
                              ("Ts", "vec3", "Ts"), ("Bs", "vec3", "Bs"), ("J", "float", "J")):
        out[name] = evaluate(geometry_program(geom, rtype, expr), inputs)
    out["hit"] = out["hit"][0] > 0.5
    out["J"] = out["J"][0]
    return out


def pixel_grid(step: float = 8.0):
    xs = np.arange(step / 2, W, step)
    ys = np.arange(step / 2, H, step)
    X, Y = np.meshgrid(xs, ys)
    return X.ravel(), Y.ravel()


def frames(step: float = 8.0, times=(0.0, 0.37, 1.0)):
    """Pixel centres on a grid, for every (t, path): flat arrays x, y, t, path."""
    x, y = pixel_grid(step)
    xs, ys, ts, ps = [], [], [], []
    for path in PATHS:
        for t in times:
            xs.append(x)
            ys.append(y)
            ts.append(np.full_like(x, t))
            ps.append(np.full_like(x, path))
    return tuple(np.concatenate(a) for a in (xs, ys, ts, ps))


# ---------------------------------------------------------------------------------------------
# An independent numpy model of §4 (different routes where possible: the saddle by solving the
# quadratic for its smallest positive root, the sphere frame by cross products).

def Rx(a, p):
    return np.stack([p[0], p[1] * np.cos(a) - p[2] * np.sin(a),
                     p[1] * np.sin(a) + p[2] * np.cos(a)])


def Ry(th, p):
    return np.stack([p[0] * np.cos(th) + p[2] * np.sin(th), p[1],
                     -p[0] * np.sin(th) + p[2] * np.cos(th)])


def model_plane(x, y, t, path):
    p1 = path < 1.5
    th = np.where(p1, t, -t)
    dx, dy, dz = x - W / 2, y + 0.5, np.full_like(x, W / 2)
    D = unit([-(dx * np.cos(th) - dz * np.sin(th)), -(dx * np.sin(th) + dz * np.cos(th)), -dy])
    O = np.where(p1, np.array([0.0, 0.0, 50.0])[:, None],
                 np.stack([300 * np.cos(th), -300 * np.sin(th), 50 + 50 * t]))
    hit = D[2] < 0
    s = O[2] / np.maximum(-D[2], 1e-6)
    P = O + s * D
    n = x.size
    ones = np.ones(n)
    zeros = np.zeros(n)
    return dict(hit=hit, P=P, uv=P[:2], N=np.stack([zeros, zeros, ones]),
                T=np.stack([ones, zeros, zeros]), B=np.stack([zeros, ones, zeros]), V=-D,
                L=unit([0.3, 0.8, 1.0])[:, None] * ones)


def model_sphere(x, y, t, path):
    p1 = path < 1.5
    alpha = np.where(p1, math.pi / 6, -math.pi / 4)
    th = np.where(p1, -t, t)
    d = np.stack([x - W / 2, y - H / 2, np.full_like(x, -W / 2)])
    D = unit(Ry(th, Rx(alpha, d)))
    O = np.stack([300 * np.sin(th), -300 * np.tan(alpha), 300 * np.cos(th)])
    # |O + sD|^2 = R^2: s^2 + 2 beta s + (O.O - R^2) = 0
    beta = dot(O, D)
    c = dot(O, O) - 175.0 ** 2
    disc = beta * beta - c
    hit = disc >= 0
    s = -beta - np.sqrt(np.maximum(disc, 0))
    P = O + s * D
    N = P / np.linalg.norm(P, axis=0)
    lam = np.arctan2(N[0], N[2])
    vth = np.arccos(np.clip(N[1], -1, 1))
    T = unit(cross(np.array([0.0, 1.0, 0.0])[:, None] * np.ones_like(x), N))  # east
    B = cross(T, N)                                                            # south
    return dict(hit=hit, P=P, uv=(320 / math.pi) * np.stack([lam, vth]), N=N, T=T, B=B, V=-D,
                L=unit([-0.3, -0.5, 1.0])[:, None] * np.ones_like(x), lam=lam)


def model_saddle(x, y, t, path):
    p1 = path < 1.5
    th = math.pi / 4 - t / 2
    alpha = np.where(p1, math.pi / 3, math.pi / 3.5) + t / 4
    phi = np.where(p1, 0.0, math.pi / 6)
    cy = np.where(p1, H / 3, H / 4)
    d = np.stack([x - W / 2, y - cy, np.full_like(x, -W / 2)])
    D = unit(Ry(th + phi, Rx(alpha, d)))
    O = np.stack([600 * np.sin(th), -600 * np.tan(alpha), 600 * np.cos(th)])
    # Q(O + sD) = A s^2 + b s + C; the smallest positive root
    A = D[0] ** 2 - D[2] ** 2
    b = 2 * (O[0] * D[0] - O[2] * D[2]) + 900 * D[1]
    C = O[0] ** 2 - O[2] ** 2 + 900 * O[1]
    disc = b * b - 4 * A * C
    sq = np.sqrt(np.maximum(disc, 0))
    with np.errstate(all="ignore"):
        lin = np.abs(A) < 1e-12
        r1 = np.where(lin, -C / b, (-b - sq) / (2 * A))
        r2 = np.where(lin, -C / b, (-b + sq) / (2 * A))
    roots = np.stack([r1, r2])
    roots = np.where((roots > 0) & (disc >= 0), roots, np.inf)
    s = roots.min(axis=0)
    hit = np.isfinite(s)
    P = O + np.where(hit, s, 0) * D
    grad = np.stack([2 * P[0], np.full_like(x, 900.0), -2 * P[2]])
    N = unit(-grad)                      # C < 0: -grad Q points toward the camera
    T = np.stack([np.ones_like(x), -2 * P[0] / 900, np.zeros_like(x)])
    B = np.stack([np.zeros_like(x), 2 * P[2] / 900, np.ones_like(x)])
    return dict(hit=hit, P=P, uv=np.stack([P[0], P[2]]) / 10, N=N, T=T, B=B, V=-D,
                L=unit([-0.3, -0.5, 1.0])[:, None] * np.ones_like(x), disc=disc, q=b + sq,
                scale=b * b + np.abs(4 * A * C))


MODELS = {"plane": model_plane, "sphere": model_sphere, "saddle": model_saddle}


# ---------------------------------------------------------------------------------------------
# Geometry: hand-computed pixels

def test_plane_known_pixels():
    # path 1, t = 0: O = (0, 0, 50) and D ~ (-(x - 240), -240, -(y + 1/2))
    r = surface("plane", [240.0, 240.0, 480.0], [49.5, 239.5, 239.5], 0.0, 1.0)
    np.testing.assert_allclose(r["P"].T, [[0, -240, 0], [0, -50, 0], [-50, -50, 0]], atol=1e-9)
    np.testing.assert_allclose(r["uv"].T, [[0, -240], [0, -50], [-50, -50]], atol=1e-9)
    assert r["hit"].all()
    np.testing.assert_allclose(r["V"][:, 1], unit([0, 240, 240]), atol=1e-12)
    np.testing.assert_allclose(r["L"][:, 0], [0.228086, 0.608229, 0.760286], atol=1e-6)
    # path 1 pans: at t = pi/2 the row centre at y = 239.5 looks along +x
    r = surface("plane", 240.0, 239.5, math.pi / 2, 1.0)
    np.testing.assert_allclose(r["P"][:, 0], [50, 0, 0], atol=1e-9)
    # path 2, t = 0: O = (300, 0, 50), the same directions
    r = surface("plane", 240.0, 49.5, 0.0, 2.0)
    np.testing.assert_allclose(r["P"][:, 0], [300, -240, 0], atol=1e-9)
    # path 2, t = 1: theta = -1, O = (300 cos 1, 300 sin 1, 100), D rotated by theta
    r = surface("plane", 240.0, 239.5, 1.0, 2.0)
    O = np.array([300 * math.cos(1), 300 * math.sin(1), 100.0])
    np.testing.assert_allclose(r["P"][:, 0], O + 100 * np.array([-math.sin(1), -math.cos(1), -1]),
                               atol=1e-9)


def test_sphere_known_pixels():
    R = 175.0
    # the principal ray (240, 160) passes through the centre and hits at R O/|O|
    for path, t, alpha, th in ((1.0, 0.0, math.pi / 6, 0.0), (1.0, 0.5, math.pi / 6, -0.5),
                               (2.0, 0.0, -math.pi / 4, 0.0), (2.0, 0.8, -math.pi / 4, 0.8)):
        r = surface("sphere", 240.0, 160.0, t, path)
        O = np.array([300 * math.sin(th), -300 * math.tan(alpha), 300 * math.cos(th)])
        n = O / np.linalg.norm(O)
        assert r["hit"][0]
        np.testing.assert_allclose(r["P"][:, 0], R * n, atol=1e-9)
        np.testing.assert_allclose(r["N"][:, 0], n, atol=1e-12)
        u = 320 / math.pi * math.atan2(n[0], n[2])
        v = 320 / math.pi * math.acos(n[1])
        np.testing.assert_allclose(r["uv"][:, 0], [u, v], atol=1e-9)
    # by hand: path 1, t = 0 hits at colatitude 2 pi/3 (v = 213.3), path 2 at pi/4 (v = 80)
    r = surface("sphere", [240.0, 240.0], [160.0, 160.0], 0.0, [1.0, 2.0])
    np.testing.assert_allclose(r["uv"].T, [[0, 640 / 3], [0, 80]], atol=1e-9)
    np.testing.assert_allclose(r["T"].T, [[1, 0, 0], [1, 0, 0]], atol=1e-12)
    # B = (cos th sin lam, -sin th, cos th cos lam) at lam = 0
    np.testing.assert_allclose(r["B"][:, 0], [0, -math.sin(2 * math.pi / 3),
                                               math.cos(2 * math.pi / 3)], atol=1e-12)
    # the light is fixed
    np.testing.assert_allclose(r["L"][:, 0], [-0.259161, -0.431934, 0.863868], atol=1e-6)


def test_sphere_pole_and_background():
    # path 2, t = 0: the north pole (0, R, 0) projects to x = 240, y = 160 + 240 tan(...)
    d = Rx(math.pi / 4, np.array([[0.0], [175.0 - 300.0], [-300.0]]))[:, 0]
    y_pole = 160.0 + d[1] * (-240.0 / d[2])
    ys = y_pole + np.array([-1e-3, -1e-9, 0.0, 1e-9, 1e-3])
    r = surface("sphere", 240.0, ys, 0.0, 2.0)
    assert r["hit"].all()
    for k in ("P", "uv", "N", "T", "B", "Ts", "Bs"):
        assert np.isfinite(r[k]).all(), k
    assert (r["uv"][1] < 0.05).all()            # v = (320/pi) vartheta ~ 0 at the pole
    np.testing.assert_allclose(r["N"][:, 2], [0, 1, 0], atol=1e-5)
    # a pixel outside the silhouette: a miss, and background 0 in the full program
    corners = (np.array([5.5, 474.5, 5.5, 474.5]), np.array([5.5, 5.5, 314.5, 314.5]))
    for path in PATHS:
        r = surface("sphere", *corners, 0.3, path)
        assert not r["hit"].any()
        # on a miss P is the closest approach: finite, outside the sphere
        assert (np.linalg.norm(r["P"], axis=0) > 175.0).all()
        for shader in ("zigzag", "checkerboard"):   # zigzag has a +0.1 ambient
            out = scene_eval(shader, "sphere", "none", *corners, 0.3, path)
            assert (out == 0).all()


def test_saddle_known_pixels():
    # path 1 (phi = 0): the principal ray (240, H/3) passes through the origin, which is on the
    # surface: P = 0, uv = 0, T = (1, 0, 0), B = (0, 0, 1), N = (0, -1, 0) facing the camera
    for t in TIMES:
        r = surface("saddle", 240.0, H / 3, t, 1.0)
        assert r["hit"][0]
        np.testing.assert_allclose(r["P"][:, 0], 0, atol=1e-9)
        np.testing.assert_allclose(r["uv"][:, 0], 0, atol=1e-9)
        np.testing.assert_allclose(r["T"][:, 0], [1, 0, 0], atol=1e-11)
        np.testing.assert_allclose(r["B"][:, 0], [0, 0, 1], atol=1e-11)
        np.testing.assert_allclose(r["N"][:, 0], [0, -1, 0], atol=1e-11)
        np.testing.assert_allclose(r["J"][0], 1.0, atol=1e-11)
    # every hit is on the surface y = (z^2 - x^2)/900
    x, y, t, p = frames(16.0)
    r = surface("saddle", x, y, t, p)
    P = r["P"][:, r["hit"]]
    ok = np.abs(P).max(axis=0) < 1e4
    np.testing.assert_allclose(P[1][ok], (P[2][ok] ** 2 - P[0][ok] ** 2) / 900, atol=1e-6)


@pytest.mark.parametrize("geom", GEOMETRIES)
def test_geometry_matches_model(geom):
    x, y, t, p = frames(8.0)
    r = surface(geom, x, y, t, p)
    m = MODELS[geom](x, y, t, p)
    if geom == "saddle":
        # away from the tangent rays, where the hit test is ill-conditioned
        clear = ((np.abs(m["disc"]) > 1e-9 * m["scale"])
                 & (np.abs(m["q"]) > 1e-6 * np.sqrt(m["scale"])))
        np.testing.assert_array_equal(r["hit"][clear], m["hit"][clear])
        sel = m["hit"] & r["hit"] & (np.abs(m["P"]).max(axis=0) < 5e3)
    else:
        np.testing.assert_array_equal(r["hit"], m["hit"])
        sel = m["hit"]
    assert sel.mean() > 0.2
    scale = np.maximum(1.0, np.abs(m["P"][:, sel]).max(axis=0))
    for k in ("P", "uv", "N", "T", "B", "V", "L"):
        err = np.abs(r[k][:, sel] - m[k][:, sel]).max(axis=0)
        tol = (1e-8 if k in ("P", "uv") else 1e-9) * scale
        assert (err <= tol).all(), (k, err.max())


# ---------------------------------------------------------------------------------------------
# Frames: N unit, facing the camera; T*, B* dual to T, B and tangent; J's sign; T*, B* are the
# surface gradients of u and v.

@pytest.mark.parametrize("geom", GEOMETRIES)
def test_frames(geom):
    x, y, t, p = frames(8.0)
    r = surface(geom, x, y, t, p)
    h = r["hit"]
    N, T, B, Ts, Bs, V, J = (r[k][..., h] for k in ("N", "T", "B", "Ts", "Bs", "V", "J"))
    np.testing.assert_allclose(np.linalg.norm(N, axis=0), 1, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(V, axis=0), 1, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(r["L"], axis=0), 1, atol=1e-12)
    assert (dot(N, V) > 0).all()                      # N faces the camera
    scale_t = np.linalg.norm(Ts, axis=0) * np.linalg.norm(N, axis=0)
    assert (np.abs(dot(Ts, N)) <= 1e-9 * np.maximum(scale_t, 1)).all()
    assert (np.abs(dot(Bs, N)) <= 1e-9 * np.maximum(np.linalg.norm(Bs, axis=0), 1)).all()
    np.testing.assert_allclose(dot(Ts, T), 1, atol=1e-9)
    np.testing.assert_allclose(dot(Bs, B), 1, atol=1e-9)
    np.testing.assert_allclose(dot(Ts, B), 0, atol=1e-9)
    np.testing.assert_allclose(dot(Bs, T), 0, atol=1e-9)
    if geom == "plane":
        np.testing.assert_allclose(J, 1, atol=1e-15)
    elif geom == "sphere":
        np.testing.assert_allclose(J, -1, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(T, axis=0), 1, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(B, axis=0), 1, atol=1e-12)
    else:
        assert (J >= 1 - 1e-12).all()
        np.testing.assert_allclose(J, np.linalg.norm(cross(T, B), axis=0), rtol=1e-12)


@pytest.mark.parametrize("geom", GEOMETRIES)
def test_dual_vectors_are_uv_gradients(geom):
    """du = k_u T*.dP and dv = k_v B*.dP along the surface, k > 0 (T along +u, B along +v).
    k = 1 on the plane. On the saddle T = dP/dP_x and B = dP/dP_z (§4.4) while
    (u, v) = (P_x, P_z)/10, so k = 1/10. On the sphere T and B are unit while
    |dP/du| = (pi R/320) sin(vartheta) and |dP/dv| = pi R/320."""
    x, y, t, p = frames(16.0)
    e = 1e-3
    r = surface(geom, x, y, t, p)
    keep = r["hit"] & (np.abs(r["P"]).max(axis=0) < 2e3) & (dot(r["N"], r["V"]) > 0.05)
    ku = kv = np.ones_like(x)
    if geom == "saddle":
        ku = kv = np.full_like(x, 0.1)
    if geom == "sphere":
        keep &= np.abs(r["uv"][0]) < 300            # away from the seam u = +-320
        kv = np.full_like(x, 320 / (math.pi * 175.0))
        ku = kv / np.sin(r["uv"][1] * math.pi / 320)
    for dx, dy in ((e, 0.0), (0.0, e)):
        a = surface(geom, x - dx, y - dy, t, p)
        b = surface(geom, x + dx, y + dy, t, p)
        k = keep & a["hit"] & b["hit"]
        dP = (b["P"] - a["P"])[:, k]
        duv = (b["uv"] - a["uv"])[:, k]
        mag = np.abs(duv).max(axis=0)
        assert (np.abs(duv[0] - ku[k] * dot(r["Ts"][:, k], dP)) <= 1e-4 * mag).all()
        assert (np.abs(duv[1] - kv[k] * dot(r["Bs"][:, k], dP)) <= 1e-4 * mag).all()


def test_plane_horizon():
    xs = np.array([-50.0, 0.5, 240.0, 479.5, 530.0])
    for path in PATHS:
        for t in TIMES:
            for y, hit in ((-0.499, True), (-0.4, True), (0.5, True), (1.5, True),
                           (-0.501, False), (-0.5 - 1e-9, False), (-10.0, False),
                           (-50.0, False)):
                r = surface("plane", xs, y, t, path)
                assert (r["hit"] == hit).all(), (path, t, y)
                for k in r:
                    assert np.isfinite(r[k]).all(), (path, t, y, k)
            r = surface("plane", xs, -0.5, t, path)            # D_z = 0 exactly: guarded
            assert np.isfinite(r["P"]).all() and not r["hit"].any()
    # |v| ~ 1.2e4 at the top row's centre (path 1, t = 0)
    r = surface("plane", 240.0, 0.5, 0.0, 1.0)
    np.testing.assert_allclose(r["uv"][:, 0], [0, -50 * 240 * 240 / 240.0], rtol=1e-6)


COVERAGE = {("plane", 1.0): 1.0, ("plane", 2.0): 1.0, ("sphere", 1.0): 0.40,
            ("sphere", 2.0): 0.24, ("saddle", 1.0): 0.80, ("saddle", 2.0): 0.75}


@pytest.mark.parametrize("geom", GEOMETRIES)
def test_coverage(geom):
    x, y = pixel_grid(1.0)
    for path in PATHS:
        for t in TIMES:
            frac = surface_hit(geom, x, y, t, path).mean()
            want = COVERAGE[geom, path]
            if geom == "plane":
                assert frac == 1.0
            else:
                assert abs(frac - want) < 0.02, (path, t, frac)


def surface_hit(geom, x, y, t, path):
    dag = geometry_program(geom, "float", "float(hit)")
    n = np.size(x)
    return evaluate(dag, {"x": x, "y": y, "t": np.full(n, t), "path": np.full(n, path)})[0] > 0.5


# ---------------------------------------------------------------------------------------------
# Parallax mappings

@lru_cache(maxsize=None)
def parallax_program(par: str):
    src = (f'import "parallax/{par}";\n'
           "vec4 main(vec2 uv, vec3 N, vec3 Ts, vec3 Bs, vec3 V, float t, float which) {\n"
           "    vec2 o = parallax_uv(uv, N, Ts, Bs, V, t);\n"
           "    vec3 n = parallax_normal(uv, N, Ts, Bs, V, t);\n"
           "    return which < 0.5 ? vec4(o, 0.0, 0.0) : vec4(n, 0.0);\n}\n")
    return compile_source(src, f"<parallax {par}>")


def parallax_eval(par, uv, N, Ts, Bs, V, t):
    dag = parallax_program(par)
    n = np.shape(uv)[1]
    ins = dict(uv=uv, N=N, Ts=Ts, Bs=Bs, V=V, t=np.broadcast_to(t, (n,)))
    o = evaluate(dag, {**ins, "which": np.zeros(n)})[:2]
    nn = evaluate(dag, {**ins, "which": np.ones(n)})[:3]
    return o, nn


def height_and_slopes(par, uv, t):
    """h, h_u, h_v through the interface, on the plane's frame: u' - u = h V.T* with V = x,
    and N' = normalize((-h_u, -h_v, 1))."""
    n = np.shape(uv)[1]
    ex, ey, ez = (np.eye(3)[i][:, None] * np.ones(n) for i in range(3))
    o, _ = parallax_eval(par, uv, ez, ex, ey, ex, t)
    h = o[0] - uv[0]
    o2, _ = parallax_eval(par, uv, ez, ex, ey, ey, t)
    np.testing.assert_allclose(o2[1] - uv[1], h, atol=1e-12)
    _, nn = parallax_eval(par, uv, ez, ex, ey, ex, t)
    return h, -nn[0] / nn[2], -nn[1] / nn[2]


def ref_height(par, u, v, t):
    if par == "bumps":
        Fu, Fv = 2 * (0.5 * u - np.floor(0.5 * u)) - 1, 2 * (0.5 * v - np.floor(0.5 * v)) - 1
        h2 = 1 - Fu ** 2 - Fv ** 2
        h = np.sqrt(np.maximum(h2, 1e-5))
        valid = h2 > 0
        return h, np.where(valid, -Fu / h, 0.0), np.where(valid, -Fv / h, 0.0)
    th = 3 * np.sqrt(u * u + v * v) - 15 * t
    return (np.sin(th) / 3, u / np.sqrt(u * u + v * v) * np.cos(th),
            v / np.sqrt(u * u + v * v) * np.cos(th))


def test_bumps_values():
    uv = np.array([[1.0, 1.5, 0.05, -1.0, 3.0], [1.0, 1.0, 0.05, 1.0, -1.5]])
    h, hu, hv = height_and_slopes("bumps", uv, 0.0)
    np.testing.assert_allclose(h, [1, math.sqrt(0.75), math.sqrt(1e-5), 1, math.sqrt(0.75)],
                               atol=1e-12)
    np.testing.assert_allclose(hu, [0, -0.5 / math.sqrt(0.75), 0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(hv, [0, 0, 0, 0, 0.5 / math.sqrt(0.75)], atol=1e-9)


def test_ripples_values():
    uv = np.array([[0.0, 1.0, 0.0, 3.0], [0.0, 0.0, -2.0, 4.0]])
    for t in (0.0, 0.3):
        h, hu, hv = height_and_slopes("ripples", uv, t)
        rho = np.hypot(uv[0], uv[1])
        np.testing.assert_allclose(h, np.sin(3 * rho - 15 * t) / 3, atol=1e-12)
        np.testing.assert_array_equal([hu[0], hv[0]], [0, 0])      # total at u = v = 0
        c = np.cos(3 * rho[1:] - 15 * t) / rho[1:]
        np.testing.assert_allclose(hu[1:], uv[0, 1:] * c, atol=1e-9)
        np.testing.assert_allclose(hv[1:], uv[1, 1:] * c, atol=1e-9)


@pytest.mark.parametrize("par", ["bumps", "ripples"])
def test_slopes_match_finite_differences(par):
    rng = np.random.default_rng(7)
    uv = rng.uniform(-9, 9, (2, 4000))
    if par == "bumps":
        Fu = 2 * (0.5 * uv[0] - np.floor(0.5 * uv[0])) - 1
        Fv = 2 * (0.5 * uv[1] - np.floor(0.5 * uv[1])) - 1
        h2 = 1 - Fu ** 2 - Fv ** 2
        keep = (np.abs(h2) > 0.05) & (np.abs(Fu) < 0.98) & (np.abs(Fv) < 0.98)
    else:
        keep = np.hypot(uv[0], uv[1]) > 0.1
    uv = uv[:, keep]
    t = 0.4
    e = 1e-5
    h, hu, hv = height_and_slopes(par, uv, t)
    hu_fd = (height_and_slopes(par, uv + [[e], [0]], t)[0]
             - height_and_slopes(par, uv - [[e], [0]], t)[0]) / (2 * e)
    hv_fd = (height_and_slopes(par, uv + [[0], [e]], t)[0]
             - height_and_slopes(par, uv - [[0], [e]], t)[0]) / (2 * e)
    np.testing.assert_allclose(hu, hu_fd, atol=1e-5 * (1 + np.abs(hu).max()))
    np.testing.assert_allclose(hv, hv_fd, atol=1e-5 * (1 + np.abs(hv).max()))
    # and the slopes are exactly those of §5.1/§5.2
    _, ru, rv = ref_height(par, uv[0], uv[1], t)
    np.testing.assert_allclose(hu, ru, atol=1e-9)
    np.testing.assert_allclose(hv, rv, atol=1e-9)


@pytest.mark.parametrize("par", PARALLAX)
def test_parallax_general_frame(par):
    """§5 with a non-orthonormal frame: N' = normalize(N - h_u T* - h_v B*),
    (u', v') = (u + h V.T*, v + h V.B*)."""
    rng = np.random.default_rng(3)
    n = 500
    uv = rng.uniform(-30, 30, (2, n))
    N = unit(rng.normal(size=(3, n)))
    Ts = rng.normal(size=(3, n))
    Bs = rng.normal(size=(3, n))
    V = unit(rng.normal(size=(3, n)))
    t = 0.7
    o, nn = parallax_eval(par, uv, N, Ts, Bs, V, t)
    if par == "none":
        np.testing.assert_array_equal(o, uv)
        np.testing.assert_array_equal(nn, N)
        return
    h, hu, hv = ref_height(par, uv[0], uv[1], t)
    np.testing.assert_allclose(o, uv + h * np.stack([dot(V, Ts), dot(V, Bs)]), atol=1e-9)
    np.testing.assert_allclose(nn, unit(N - hu * Ts - hv * Bs), atol=1e-9)


FLAT = ('// flat: diffuse white, to look at normals\nimport "lighting";\n'
        "float shade(vec3 normal, vec3 light) { return lambert(light, normal); }\n")


def test_bumps_are_raised_and_lit_from_plus_y(tmp_path):
    """On the plane the bumps are bright on their +v (+y) flanks and dark on their -v flanks,
    as raised hemispheres under L = normalize(0.3, 0.8, 1.0), and flat between them."""
    # at the normal level: the +v flank tilts toward +y
    uv = np.array([[1.0, 1.0, 1.0, 0.02], [1.0, 1.6, 0.4, 0.02]])
    n = uv.shape[1]
    ex, ey, ez = (np.eye(3)[i][:, None] * np.ones(n) for i in range(3))
    _, nn = parallax_eval("bumps", uv, ez, ex, ey, ez, 0.0)
    np.testing.assert_allclose(nn[:, 0], [0, 0, 1], atol=1e-12)
    assert nn[1, 1] > 0.5 and nn[1, 2] < -0.5
    np.testing.assert_allclose(nn[:, 3], [0, 0, 1], atol=1e-12)
    # in the image: a diffuse-only shader, pixels classified by where their ray meets the plane
    x, y = np.meshgrid(np.arange(160, 320, 0.5) + 0.25, np.arange(250, 320, 0.5) + 0.25)
    x, y = x.ravel(), y.ravel()
    flat_shader = tmp_path / "flat.shd"
    flat_shader.write_text(FLAT)
    out = scene_eval(str(flat_shader), "plane", "bumps", x, y, 0.0, 1.0)[0]
    uv0 = surface("plane", x, y, 0.0, 1.0)["uv"]
    Fu = 2 * (0.5 * uv0[0] - np.floor(0.5 * uv0[0])) - 1
    Fv = 2 * (0.5 * uv0[1] - np.floor(0.5 * uv0[1])) - 1
    inside = 1 - Fu ** 2 - Fv ** 2 > 0.3
    top = inside & (Fv > 0.3)
    bottom = inside & (Fv < -0.3)
    flat = 1 - Fu ** 2 - Fv ** 2 < -0.05
    assert top.sum() > 100 and bottom.sum() > 100
    assert out[top].mean() > out[bottom].mean() + 0.3
    # between the bumps the plane is flat: L.N = L_z (u' moves by sqrt(1e-5) only)
    np.testing.assert_allclose(out[flat], 0.760286, atol=1e-5)


# ---------------------------------------------------------------------------------------------
# Base shaders: numpy transcriptions of §6/§7, evaluated on random surface records

def fract(x):
    return x - np.floor(x)


def lambert(L, N):
    return np.maximum(dot(L, N), 0.0)


def phong(L, N, V, p, gate):
    LN = lambert(L, N)
    R = 2 * LN * N - L
    s = np.maximum(dot(R, V), 0.0) ** p
    return np.where(LN > 0, s, 0.0) if gate else s


def ref_checkerboard(u, v, N, L, V, t, gabor):
    s = (fract(u / 20) >= 0.5) * 1.0
    q = (fract(v / 20) >= 0.5) * 1.0
    pattern = s * q + (1 - s) * (1 - q)
    return np.broadcast_to(lambert(L, N) * pattern + phong(L, N, V, 50, False), (3, u.size))


def _circle_rho(u, v):
    r, g = 25 / 3, 5 / 3
    xm = 20 * fract(u / 20) - g
    ym = 20 * fract(v / 20) - g
    return np.sqrt((xm - r) ** 2 + (ym - r) ** 2)


def ref_circles(u, v, N, L, V, t, gabor):
    ind = 0.5 - 0.5 * np.sign(_circle_rho(u, v) - 25 / 3)
    return np.broadcast_to(lambert(L, N) * ind, (3, u.size))


def ref_color_circles(u, v, N, L, V, t, gabor):
    i = u / 20 - fract(u / 20)
    j = v / 20 - fract(v / 20)
    rv = (0.8 + 0.1 * np.sin(i + j) + 0.1 * np.cos(i - j)) * 25 / 3
    ind = 0.5 - 0.5 * np.sign(_circle_rho(u, v) - rv)
    col = np.stack([0.6 + 0.4 * np.sin(u / 10), 0 * u, 0.5 + 0.5 * np.cos(v / 10)])
    return col * lambert(L, N) * ind + phong(L, N, V, 25, True)


PALETTE = np.array([[0, 0, 0], [1, 0, 0], [1, 0.27, 0], [1, 0.65, 0], [1, 1, 0], [1, 1, 1.0]])


def _fire_interp(s):
    sm = s - 6 * np.floor(s / 6)
    phi = 1 - fract(s)

    def lerp(a, b):
        return phi * PALETTE[a][:, None] + (1 - phi) * PALETTE[b][:, None]
    col = lerp(0, 1)
    for k in range(1, 6):
        col = np.where(sm >= k, lerp(k, (k + 1) % 6), col)
    return col


def ref_fire(u, v, N, L, V, t, gabor):
    X, Y = u, v + 55
    m = 0.5 + 0.5 * np.sign(0.5 * np.sin(X + 0.8 * np.sin(Y)))
    s1 = 2 * np.sin(0.005 * X * X + t) + Y + 5 * t
    col = np.where(m >= 1, _fire_interp(s1), _fire_interp(s1 + 1.5))
    return col * lambert(L, N) + phong(L, N, V, 25, True)


def ref_quadratic_sine(u, v, N, L, V, t, gabor):
    X, Y = u, v + 55
    a, b, c = 3 * np.cos(t) + 0.01, 3 * np.sin(t) + 0.01, 3 * np.sin(t) * np.cos(t) + 0.01
    w = fract(0.2 * np.sin(X + Y) + 0.003 * (a * X * X + b * Y * Y + c * X * Y))
    col = w * np.ones((3, 1)) + (1 - w) * np.array([[0], [0], [1.0]])
    return col * lambert(L, N) + phong(L, N, V, 25, True)


def ref_zigzag(u, v, N, L, V, t, gabor):
    R = 2 * dot(L, N) * N - L
    d = np.maximum(dot(L, N), 0)
    spec = np.maximum(dot(R, V), 0) ** 50
    uz = u + 0.8 * np.sin(v)
    m = 0.5 + 0.5 * np.sign(0.5 * np.sin(uz))
    c1, c2 = np.ones((3, 1)), np.array([[0.3], [0.3], [1.0]])
    diff = m * (c1 + (c2 - c1) * (0.5 + 0.5 * np.cos(uz / 2)))
    return 0.8 * d * diff + spec + 0.1


def ref_bricks(u, v, N, L, V, t, gabor):
    xm = u - 20 * np.floor(u / 20)
    ym = v - 5 * np.floor(v / 5)
    row = (v - 10 * np.floor(v / 10)) >= 5
    stag = (xm + 10) - 20 * np.floor((xm + 10) / 20)
    n = 0.5 + 0.5 * gabor
    c = n * np.array([[0.49], [0.02], [0.11]]) + (1 - n) * np.array([[0.7], [0.02], [0.05]])
    mortar = np.full((3, 1), 0.7)
    c = np.where(0.5 >= ym, mortar, c)
    vb = np.where(row, xm, stag)
    c = np.where(0.5 >= vb, mortar, c)
    return c * lambert(L, N) + phong(L, N, V, 25, True)


REFS = {name: globals()[f"ref_{name}"] for name in SHADERS}
ARG_OF = {"position": "P", "uv": "uv", "normal": "N", "tangent": "T", "binormal": "B",
          "light": "L", "viewer": "V", "time": "t"}


@lru_cache(maxsize=None)
def shade_program(shader: str):
    """main(uv, N, L, V, P, T, B, t) = vec3(shade(...)), the shader without a scene."""
    path = Path(shader) if shader.endswith(".shd") else EXAMPLES / f"{shader}.shd"
    m = re.search(r"^(float|vec3)\s+shade\s*\(([^)]*)\)", path.read_text(), re.M)
    names = [p.split()[-1] for p in m.group(2).split(",") if p.strip()]
    args = ", ".join(ARG_OF[n] for n in names)
    src = (f'import "{path}";\n'
           "vec3 main(vec2 uv, vec3 N, vec3 L, vec3 V, vec3 P, vec3 T, vec3 B, float t) {\n"
           f"    return vec3(shade({args}));\n}}\n")
    return compile_source(src, f"<shade {shader}>")


def shade_eval(shader, uv, N, L, V, t):
    dag = shade_program(shader)
    n = uv.shape[1]
    ins = dict(uv=uv, N=N, L=L, V=V, t=np.broadcast_to(t, (n,)), P=np.zeros((3, n)),
               T=np.zeros((3, n)), B=np.zeros((3, n)))
    return evaluate(dag, {d.name: ins[d.name] for d in dag.inputs})


@lru_cache(maxsize=None)
def _gabor_program():
    return compile_source("float main(float u, float v) { return gabor(u, v); }\n")


def gabor_values(u, v):
    return evaluate(_gabor_program(), {"u": u, "v": v})[0]


def random_records(n, seed):
    rng = np.random.default_rng(seed)
    uv = rng.uniform(-150, 150, (2, n))
    N = unit(rng.normal(size=(3, n)))
    L = unit(N + rng.normal(size=(3, n)))        # mostly LN > 0, some below the horizon
    V = unit(N + 0.7 * rng.normal(size=(3, n)))
    R = 2 * dot(L, N) * N - L
    V[:, : n // 4] = R[:, : n // 4] + 0.05 * rng.normal(size=(3, n // 4))  # highlights
    return uv, N, L, unit(V)


@pytest.mark.parametrize("shader", SHADERS)
def test_shader_matches_spec(shader):
    uv, N, L, V = random_records(3000, SHADERS.index(shader))
    g = gabor_values(uv[0], uv[1]) if shader == "bricks" else None
    for t in (0.0, 0.3, 1.0):
        got = shade_eval(shader, uv, N, L, V, t)
        want = REFS[shader](uv[0], uv[1], N, L, V, t, g)
        np.testing.assert_allclose(got, want, atol=1e-9, err_msg=f"t={t}")


# ---------------------------------------------------------------------------------------------
# Looks (§13): with L = N = z and V = x the diffuse factor is 1 and the specular 0

def looks(shader, u, v, t=0.0):
    u, v = np.broadcast_arrays(np.asarray(u, float), np.asarray(v, float))
    n = u.size
    ez = np.array([0, 0, 1.0])[:, None] * np.ones(n)
    ex = np.array([1.0, 0, 0])[:, None] * np.ones(n)
    return shade_eval(shader, np.stack([u, v]), ez, ez, ex, t)


def test_checkers_of_10_units():
    # squares of 10 units: constant inside, flipping across multiples of 10
    got = looks("checkerboard", [5, 15, 15, 5, -5, 25, 9.99, 10.01], [5, 5, 15, 15, 5, 5, 5, 5])
    np.testing.assert_array_equal(got[0], [1, 0, 1, 0, 0, 1, 1, 0])
    rng = np.random.default_rng(0)
    u, v = rng.uniform(-100, 100, (2, 2000))
    got = looks("checkerboard", u, v)[0]
    want = ((np.floor(u / 10) + np.floor(v / 10)) % 2 == 0) * 1.0
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(looks("checkerboard", u + 20, v - 40)[0], got)


def test_circles_of_radius_25_3_in_20_tiles():
    r = 25 / 3
    # tile centres (10 + 20i, 10 + 20j); inside up to r, outside beyond
    got = looks("circles", [10, 10 + r - 1e-6, 10 + r + 1e-6, 30, -10, 0, 10],
                [10, 10, 10, -30, 50, 0, 10 - r + 1e-6])[0]
    np.testing.assert_array_equal(got, [1, 1, 0, 1, 1, 0, 1])
    rng = np.random.default_rng(1)
    u, v = rng.uniform(-100, 100, (2, 4000))
    got = looks("circles", u, v)[0]
    dist = np.hypot(u - (20 * np.floor(u / 20) + 10), v - (20 * np.floor(v / 20) + 10))
    want = (dist < r) * 1.0
    far = np.abs(dist - r) > 1e-9
    np.testing.assert_array_equal(got[far], want[far])
    assert abs(got.mean() - math.pi * r * r / 400) < 0.03


def test_color_circles_radii():
    # tile (0, 0): r_v = (0.8 + 0 + 0.1) r = 7.5; tile (1, 0): (0.8 + 0.1 sin 1 + 0.1 cos 1) r
    r1 = (0.8 + 0.1 * math.sin(1) + 0.1 * math.cos(1)) * 25 / 3
    got = looks("color_circles", [10, 17.4, 17.6, 30 + r1 - 1e-6, 30 + r1 + 1e-6],
                [10, 10, 10, 10, 10])
    assert (got[0] > 0).tolist() == [True, True, False, True, False]
    np.testing.assert_allclose(got[:, 0], [0.6 + 0.4 * math.sin(1), 0, 0.5 + 0.5 * math.cos(1)],
                               atol=1e-12)


def test_red_bricks_with_grey_mortar():
    # horizontal mortar where mod(v, 5) <= 0.5; vertical mortar at u = 0 (mod 20) in the upper
    # half of each 10-unit double row and at u = 10 (mod 20) in the lower half
    u = np.array([5.0, 5.0, 0.25, 10.25, 10.25, 0.25, 20.25, -9.75, 7.0, 7.0])
    v = np.array([0.25, 5.3, 7.5, 7.5, 2.5, 2.5, 17.5, 12.5, 2.5, 7.5])
    c = looks("bricks", u, v)
    mortar = [True, True, True, False, True, False, True, True, False, False]
    for k, is_mortar in enumerate(mortar):
        if is_mortar:
            np.testing.assert_allclose(c[:, k], 0.7, atol=1e-12)
        else:
            assert c[0, k] > 0.3 and abs(c[1, k] - 0.02) < 1e-12 and c[2, k] < 0.2, c[:, k]
    # bricks are 20 x 5: the pattern repeats every 20 in u and every 10 in v, and the mortar
    # covers about 1 - (19.5/20)(4.5/5) of the area
    rng = np.random.default_rng(2)
    u, v = rng.uniform(-200, 200, (2, 4000))
    is_mortar = np.all(np.abs(looks("bricks", u, v) - 0.7) < 1e-12, axis=0)
    np.testing.assert_array_equal(is_mortar,
                                  np.all(np.abs(looks("bricks", u + 40, v - 30) - 0.7) < 1e-12,
                                         axis=0))
    assert abs(is_mortar.mean() - (1 - 19.5 / 20 * 4.5 / 5)) < 0.02


# ---------------------------------------------------------------------------------------------
# Whole programs

@lru_cache(maxsize=None)
def scene_program(shader, geom, par):
    path = shader if shader.endswith(".shd") else EXAMPLES / f"{shader}.shd"
    return compile_scene(path, Scene(geom, par)).dag


def scene_eval(shader, geom, par, x, y, t, path):
    x, y, t, path = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (x, y, t, path)))
    return evaluate(scene_program(shader, geom, par),
                    {"x": x.ravel(), "y": y.ravel(), "t": t.ravel(), "path": path.ravel()})


def totality_points():
    """A coarse grid over [-50, 530] x [-50, 370] plus the plane's horizon, the image centre
    lines and the sphere's north pole on path 2; for every t in {0, 1/2, 1} and both paths."""
    X, Y = np.meshgrid(np.linspace(-50, 530, 30), np.linspace(-50, 370, 22))
    x, y = [X.ravel()], [Y.ravel()]
    xs = np.linspace(-50, 530, 13)
    for row in (-0.5 - 1e-9, -0.5, -0.5 + 1e-9, 0.5, 160.0, H / 3, H / 4, 258.8234):
        x.append(xs)
        y.append(np.full_like(xs, row))
    x.append(np.full(5, 240.0))
    y.append(np.array([-50, 106.66666666666667, 258.8234, 319.5, 370]))
    x, y = np.concatenate(x), np.concatenate(y)
    k = len(TIMES) * len(PATHS)
    return (np.tile(x, k), np.tile(y, k), np.repeat([t for _ in PATHS for t in TIMES], x.size),
            np.repeat([p for p in PATHS for _ in TIMES], x.size))


@pytest.mark.parametrize("shader,par,geom", scene_params("shader,par,geom", 0))
def test_program_total(shader, par, geom):
    x, y, t, p = totality_points()
    out = scene_eval(shader, geom, par, x, y, t, p)
    assert out.shape == (3, x.size)
    bad = ~np.isfinite(out).all(axis=0)
    assert not bad.any(), list(zip(x[bad], y[bad], t[bad], p[bad]))[:5]
    # hit . c: the background is 0 (zigzag's ambient included)
    miss = ~surface_hit_points(geom, x, y, t, p)
    np.testing.assert_array_equal(out[:, miss], 0.0)
    if geom != "plane":
        assert miss.any()


def surface_hit_points(geom, x, y, t, p):
    return evaluate(geometry_program(geom, "float", "float(hit)"),
                    {"x": x, "y": y, "t": t, "path": p})[0] > 0.5


@pytest.mark.slow
@pytest.mark.parametrize("geom", GEOMETRIES)
@pytest.mark.parametrize("par", PARALLAX)
@pytest.mark.parametrize("shader", SHADERS)
def test_program_total_dense(shader, par, geom):
    """A denser, jittered version of the totality check."""
    rng = np.random.default_rng(zlib.crc32(f"{shader}_{par}@{geom}".encode()))
    n = 20000
    x = rng.uniform(-50, 530, n)
    y = rng.uniform(-50, 370, n)
    t = rng.uniform(0, 1, n)
    p = rng.choice(PATHS, n)
    out = scene_eval(shader, geom, par, x, y, t, p)
    assert np.isfinite(out).all()


@pytest.mark.parametrize("shader,par,geom", scene_params("shader,par,geom", 1))
def test_program_smoothed_finite(shader, par, geom):
    """g under the all-gaussian schedule (sigma = 1/2 px on x, y) is finite at pixel centres,
    silhouettes and the plane's top rows included (§13)."""
    from shd_lang.rules.lower import LowerConfig, lower
    from shd_lang.rules.schedule import Schedule
    x, y = pixel_grid(20.0)
    x = np.concatenate([x, np.arange(0.5, W, 40.0)])
    y = np.concatenate([y, np.full(12, 0.5)])
    n = x.size
    dag = scene_program(shader, geom, par)
    sample = {"x": x, "y": y, "t": np.zeros(n), "path": np.ones(n)}
    sm = lower(dag, Schedule.uniform("gaussian"), {"x": 0.5, "y": 0.5},
               LowerConfig(sample_points=sample))
    runs = [(path, t) for path in PATHS for t in (0.0, 1.0)]  # one evaluation for them all
    out = evaluate(sm.dag, {"x": np.tile(x, len(runs)), "y": np.tile(y, len(runs)),
                            "t": np.repeat([t for _, t in runs], n),
                            "path": np.repeat([p for p, _ in runs], n)})
    bad = ~np.isfinite(out).all(axis=0).reshape(len(runs), n).all(axis=1)
    assert not bad.any(), [runs[i] for i in np.flatnonzero(bad)]
