"""Obstacle sets beyond circles (issue 11): each distance against an exact reference, the ROS loader
against hand-computed cells, unions, inflation and the safe levels for every set."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mininav as mn
from mininav.errors import InvalidArgumentError, MapFileError, MininavError

yaml = pytest.importorskip("yaml")
PIL = pytest.importorskip("PIL.Image")
from matplotlib.path import Path as MplPath  # noqa: E402  (the test extra has matplotlib)

RNG = np.random.default_rng(11)


# --------------------------------------------------------------------------- exact references
def grid_exact(occ, res, origin, Z, outside="occupied"):
    """Brute force: the signed distance to the union of the occupied squares (and the outside)."""
    occ = np.asarray(occ, bool)
    R, C = occ.shape
    ox, oy = origin
    ii, jj = np.nonzero(occ)
    fi, fj = np.nonzero(~occ)

    def to_boxes(i, j):
        x0, y0 = ox + j * res, oy + i * res
        dx = np.maximum(0, np.maximum(x0[None] - Z[:, :1], Z[:, :1] - (x0[None] + res)))
        dy = np.maximum(0, np.maximum(y0[None] - Z[:, 1:], Z[:, 1:] - (y0[None] + res)))
        return np.min(np.hypot(dx, dy), axis=1) if len(i) else np.full(len(Z), np.inf)

    x_lo, y_lo, x_hi, y_hi = ox, oy, ox + C * res, oy + R * res
    inside_rect = (Z[:, 0] >= x_lo) & (Z[:, 0] <= x_hi) & (Z[:, 1] >= y_lo) & (Z[:, 1] <= y_hi)
    to_occ = to_boxes(ii, jj)
    to_free = to_boxes(fi, fj)
    border = np.minimum.reduce([Z[:, 0] - x_lo, Z[:, 1] - y_lo, x_hi - Z[:, 0], y_hi - Z[:, 1]])
    if outside == "occupied":
        to_occ = np.where(inside_rect, np.minimum(to_occ, np.maximum(border, 0)), 0.0)
    else:
        to_free = np.where(inside_rect, np.minimum(to_free, np.maximum(border, 0)), 0.0)
    # inside the obstacles (to_occ == 0) the signed distance is minus the way to free space
    return np.where(to_occ > 0, to_occ, -to_free)


def polygon_exact(polys, Z, step=2e-4):
    """An upper bound within step/2 of the exact distance (dense boundary samples), signed by matplotlib."""
    pts = []
    for v in polys:
        v = np.asarray(v, float)
        for a, b in zip(v, np.roll(v, -1, axis=0), strict=True):
            n = max(2, int(np.linalg.norm(b - a) / step) + 1)
            pts.append(a + np.linspace(0, 1, n)[:, None] * (b - a))
    pts = np.vstack(pts)
    from scipy.spatial import cKDTree

    d, _ = cKDTree(pts).query(Z)
    inside = np.zeros(len(Z), bool)
    for v in polys:
        inside |= MplPath(np.asarray(v, float)).contains_points(Z)
    return np.where(inside, -d, d)


def random_grid(shape=(23, 31), p=0.2, seed=0):
    return np.random.default_rng(seed).uniform(size=shape) < p


# --------------------------------------------------------------------------- OccupancyGrid
@pytest.mark.parametrize("outside", ["occupied", "free"])
@pytest.mark.parametrize("seed", [0, 1])
def test_grid_distance_is_a_lower_bound_within_one_diagonal(outside, seed):
    occ = random_grid(seed=seed)
    res, origin = 0.1, (-1.2, 0.7)
    g = mn.OccupancyGrid(occ, res, origin, outside=outside)
    lo, hi = g.extent()
    Z = RNG.uniform(lo, hi, size=(3000, 2))
    exact = grid_exact(occ, res, origin, Z, outside)
    d = g.distance(Z)
    assert np.all(d <= exact + 1e-12)
    assert np.all(d >= exact - math.sqrt(2) * res - 1e-12)
    # the scalar path agrees with the batch
    for z in Z[:200]:
        assert g.distance(z) == pytest.approx(g.distance(z[None])[0], abs=1e-12)


def test_grid_distance_is_exact_at_cell_corners_and_a_bound_outside_the_map():
    occ = random_grid(seed=3)
    res, origin = 0.25, (2.0, -1.0)
    g = mn.OccupancyGrid(occ, res, origin)
    R, C = occ.shape
    jj, ii = np.meshgrid(np.arange(C + 1), np.arange(R + 1))
    V = np.column_stack([origin[0] + jj.ravel() * res, origin[1] + ii.ravel() * res])
    exact = grid_exact(occ, res, origin, V)
    free_corner = exact > 0
    assert np.allclose(g.distance(V)[free_corner], exact[free_corner], atol=1e-12)
    far = np.array([[origin[0] - 1.0, 0.0], [100.0, 100.0], [origin[0] + 1.0, origin[1] - 0.3]])
    assert np.all(g.distance(far) <= grid_exact(occ, res, origin, far) + 1e-12)
    assert np.all(g.distance(far) < 0)


def test_grid_with_no_obstacles_and_a_free_outside_is_empty():
    g = mn.OccupancyGrid(np.zeros((4, 5), bool), 1.0, outside="free")
    assert len(g) == 0
    assert g.distance(np.array([1.0, 1.0])) == math.inf


def test_grid_describes_cells_and_the_outside():
    occ = np.zeros((4, 5), bool)
    occ[2, 3] = True
    g = mn.OccupancyGrid(occ, 0.5, (1.0, 2.0))
    assert len(g) == 2
    assert g.describe(0) == "occupied cell (row 2, col 3) at x in [2.5, 3], y in [3, 3.5]"
    assert "outside the map" in g.describe(1)
    assert g.nearest_cell([2.7, 2.9]) == 0
    assert g.nearest_cell([1.05, 2.05]) == 1


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(occupied=np.zeros(3), resolution=1.0), "occupied must be a 2-D array"),
        (dict(occupied=np.zeros((2, 2)), resolution=0.0), "resolution"),
        (dict(occupied=np.zeros((2, 2)), resolution=1.0, origin=(0, 0, 0)), "origin"),
        (dict(occupied=np.zeros((2, 2)), resolution=1.0, outside="unknown"), "outside must be"),
        (dict(occupied=np.full((2, 2), 3), resolution=1.0), "occupied must be boolean"),
    ],
)
def test_grid_bad_arguments(kwargs, match):
    with pytest.raises(InvalidArgumentError, match=match):
        mn.OccupancyGrid(**kwargs)


# --------------------------------------------------------------------------- Polygons
SQUARE = [[0, 0], [1, 0], [1, 1], [0, 1]]
TRIANGLE = [[2, 0], [3, 0], [2.5, 1.2]]
L_SHAPE = [[4, 0], [6, 0], [6, 0.5], [4.5, 0.5], [4.5, 2], [4, 2]]


def test_polygon_distance_matches_an_exact_reference_on_random_points():
    polys = [SQUARE, TRIANGLE, L_SHAPE]
    P = mn.Polygons(polys)
    Z = RNG.uniform([-1, -1], [7, 3], size=(2000, 2))
    ref = polygon_exact(polys, Z)
    d = P.distance(Z)
    out = ref > 0  # outside, ref is an upper bound of the true distance; inside, within 1e-4 below it
    assert np.all(d[out] <= ref[out] + 1e-12) and np.all(d[~out] <= ref[~out] + 1e-4)
    assert np.all(np.abs(d - ref) <= 1.5e-4)  # and exact to the reference's own resolution
    assert P.distance(np.array([0.5, 0.5])) == pytest.approx(-0.5)
    assert P.distance(np.array([1.5, 0.5])) == pytest.approx(0.5)
    assert P.distance(Z[7]) == pytest.approx(d[7], abs=1e-12)


def test_polygon_path_clearance_is_exact_and_sees_crossings():
    P = mn.Polygons([SQUARE, L_SHAPE])
    path = mn.Path.polyline([[-0.5, 1.5], [3.0, 1.5], [3.0, -0.7]])
    ref = polygon_exact([SQUARE, L_SHAPE], path.sample(1e-4)[1]).min()
    c = P.path_clearance(path)
    assert c.clearance == pytest.approx(ref, abs=1e-4) and c.clearance <= ref + 1e-9
    through = mn.Path.polyline([[-0.5, 0.5], [1.5, 0.5]])
    assert P.path_clearance(through).clearance <= 0
    grazing = mn.Path.polyline([[-0.5, 1.0], [2.0, 1.0]])  # along the top edge
    assert P.path_clearance(grazing).clearance <= 0


def test_polygon_quadratic_minimum_is_exact():
    P = mn.Polygons([SQUARE, TRIANGLE])
    S = np.array([[2.0, 0.3], [0.3, 0.5]])
    fn = P.quadratic_minimum(S)
    q, _ = P.boundary_samples(20000)
    for ze in RNG.uniform([-1, -1], [4, 2.5], size=(30, 2)):
        w = q - ze
        ref = np.min(np.einsum("ij,jk,ik->i", w, S, w))
        inside = P.distance(ze) <= 0
        assert fn(ze) == pytest.approx(0.0 if inside else ref, rel=1e-3, abs=1e-6)
        assert fn(ze) <= ref + 1e-12


@pytest.mark.parametrize(
    "polys, match",
    [([[[0, 0], [1, 1]]], r"polygons\[0\] must have shape"), ([[[0, 0], [1, 1], [2, 2]]], "zero area")],
)
def test_polygon_bad_arguments(polys, match):
    with pytest.raises(InvalidArgumentError, match=match):
        mn.Polygons(polys)


# --------------------------------------------------------------------------- PointCloud
@pytest.mark.parametrize("dim, radius", [(2, 0.0), (2, 0.15), (3, 0.1)])
def test_point_cloud_distance_is_exact(dim, radius):
    pts = RNG.uniform(0, 5, size=(400, dim))
    pc = mn.PointCloud(pts, radius)
    Z = RNG.uniform(-1, 6, size=(500, dim))
    ref = np.min(np.linalg.norm(Z[:, None] - pts[None], axis=2), axis=1) - radius
    assert np.allclose(pc.distance(Z), ref, atol=1e-12)
    assert pc.distance(Z[0]) == pytest.approx(ref[0], abs=1e-12)


def test_point_cloud_path_clearance_is_exact():
    pts = RNG.uniform(0, 5, size=(2000, 2))
    pc = mn.PointCloud(pts, 0.02)
    path = mn.Path.polyline([[-1, -1], [2.5, 2.5], [6, 0]])
    samples = path.sample(1e-4)[1]
    ref = np.min(mn.PointCloud(pts, 0.02).distance(samples))
    c = pc.path_clearance(path)
    assert c.clearance <= ref + 1e-12 and c.clearance >= ref - 1e-4
    assert c.index >= 0 and "point" in pc.describe(c.index)


def test_point_cloud_inflates_exactly_and_samples_its_boundary():
    pc = mn.PointCloud([[0.0, 0.0], [3.0, 0.0]], 0.2)
    assert isinstance(pc.inflate(0.1), mn.PointCloud)
    assert pc.inflate(0.1).distance(np.array([1.0, 0.0])) == pytest.approx(0.7)
    Q, delta = pc.boundary_samples(90)
    assert Q.shape == (180, 2) and np.allclose(np.abs(pc.distance(Q)), 0, atol=1e-12)
    Q0, delta0 = mn.PointCloud([[1.0, 2.0]]).boundary_samples(10)
    assert Q0.tolist() == [[1.0, 2.0]] and delta0.tolist() == [0.0]


# --------------------------------------------------------------------------- union, inflation
def test_union_and_inflation_of_mixed_sets():
    occ = np.zeros((10, 10), bool)
    occ[4:6, 4:6] = True
    g = mn.OccupancyGrid(occ, 0.2)
    P = mn.Polygons([[[0.2, 0.2], [0.6, 0.2], [0.6, 0.6]]])
    pc = mn.PointCloud([[1.6, 1.6]], 0.05)
    u = g | P | pc
    assert len(u) == len(g) + len(P) + len(pc)
    Z = RNG.uniform(0, 2, size=(300, 2))
    assert np.allclose(u.distance(Z), np.minimum.reduce([g.distance(Z), P.distance(Z), pc.distance(Z)]))
    inf = u.inflate(0.1)
    assert np.allclose(inf.distance(Z), u.distance(Z) - 0.1)
    lo, hi = inf.extent()
    assert np.allclose(lo, -0.1) and np.allclose(hi, 2.1)


# --------------------------------------------------------------------------- safe levels
def _square_room_grid():
    occ = np.zeros((40, 60), bool)
    occ[15:25, 25:35] = True
    return mn.OccupancyGrid(occ, 0.1)


@pytest.mark.parametrize(
    "make",
    [
        lambda: _square_room_grid(),
        lambda: mn.Polygons([[[2.5, 1.5], [3.5, 1.5], [3.5, 2.5], [2.5, 2.5]]]),
        lambda: mn.PointCloud(np.column_stack([np.linspace(2.5, 3.5, 40), np.full(40, 2.0)]), 0.05),
    ],
    ids=["grid", "polygons", "points"],
)
@pytest.mark.parametrize("system", ["double_integrator", "extended_unicycle"])
def test_every_set_gets_a_radial_level_and_a_sampled_level_below_it(make, system):
    obs = make()
    sys_ = mn.DoubleIntegrator() if system == "double_integrator" else mn.ExtendedUnicycle()
    cert = mn.default_certificate(sys_)
    level = mn.make_safe_level(cert, obs)
    assert isinstance(level, mn.RadialLevel)
    sampled = mn.make_safe_level(cert, obs, "sampled", points_per_circle=40)
    x = np.zeros(sys_.n)
    for ze in ([1.0, 1.0], [1.8, 2.0], [4.5, 3.2]):
        ze = np.asarray(ze)
        x[:2] = ze
        assert 0 < level(x, ze) == pytest.approx(cert.radial_level(max(obs.distance(ze), 0.0)))
        if system == "double_integrator":  # the exact level is the radial one: sampling never exceeds it
            assert sampled(x, ze) <= level(x, ze) + 1e-9


def test_anisotropic_quadratic_level_is_exact_for_polygons_and_falls_back_for_grids():
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0]], float)
    B = np.array([[0, 0], [0, 0], [1, 0], [0, 1]], float)
    C = np.array([[1, 0, 0, 0], [0, 1, 0, 0]], float)
    cert = mn.QuadraticCertificate.lqr(mn.LinearSystem(A, B, C), Q=np.diag([4.0, 1.0, 1.0, 1.0]))
    assert not cert.isotropic
    S = cert.quadratic_form
    poly = mn.Polygons([[[2.5, 1.5], [3.5, 1.5], [3.5, 2.5], [2.5, 2.5]]])
    lvl = mn.make_safe_level(cert, poly)
    assert isinstance(lvl, mn.QuadraticLevel)
    q, _ = poly.boundary_samples(5000)
    ze = np.array([1.0, 1.0])
    ref = np.min(np.einsum("ij,jk,ik->i", q - ze, S, q - ze))
    assert lvl(np.zeros(4), ze) == pytest.approx(ref, rel=1e-4)
    grid_level = mn.make_safe_level(cert, _square_room_grid())
    assert isinstance(grid_level, mn.RadialLevel)
    lam = float(np.linalg.eigvalsh(S)[0])
    d = _square_room_grid().distance(ze)
    assert grid_level(np.zeros(4), ze) == pytest.approx(lam * d**2, rel=1e-9)


# --------------------------------------------------------------------------- ROS loader
def _write_map(
    tmp_path,
    pixels,
    name="m",
    ext="pgm",
    mode=None,
    negate=0,
    origin=(0.0, 0.0, 0.0),
    occ=0.65,
    free=0.196,
    pil_mode=None,
    extra="",
):
    from PIL import Image

    img = (
        Image.fromarray(np.asarray(pixels, dtype=np.uint8), mode=pil_mode)
        if pil_mode
        else (Image.fromarray(np.asarray(pixels, dtype=np.uint8)))
    )
    img.save(tmp_path / f"{name}.{ext}")
    lines = [
        f"image: {name}.{ext}",
        "resolution: 0.5",
        f"origin: [{origin[0]}, {origin[1]}, {origin[2]}]",
        f"occupied_thresh: {occ}",
        f"free_thresh: {free}",
        f"negate: {negate}",
    ]
    if mode:
        lines.append(f"mode: {mode}")
    (tmp_path / f"{name}.yaml").write_text("\n".join(lines) + "\n" + extra)
    return tmp_path / f"{name}.yaml"


# grey values: with the default thresholds p = (255 - g) / 255: 0 -> 1.0 occupied, 254 -> 0.004 free,
# 205 -> 0.196 (not < 0.196: unknown), 206 -> 0.192 free, 89 -> 0.651 occupied, 90 -> 0.647 unknown
PIX = [[0, 254, 205, 206], [89, 90, 255, 100]]


def test_loader_trinary_against_hand_computed_cells(tmp_path):
    g = mn.OccupancyGrid.from_ros(_write_map(tmp_path, PIX), unknown="free")
    # image row 0 is the top: grid row 1.  occupied: 0 and 89 only
    assert g.occupied.tolist() == [[True, False, False, False], [True, False, False, False]]
    g2 = mn.OccupancyGrid.from_ros(_write_map(tmp_path, PIX))  # unknown -> occupied (default)
    assert g2.occupied.tolist() == [[True, True, False, True], [True, False, True, False]]
    assert g2.unknown_cells == 3 and g2.outside == "occupied" and g.outside == "free"


def test_loader_the_thresholds_decide_not_the_grey_value(tmp_path):
    # a public map's convention: free_thresh 0.25 makes grey 205 (p = 0.196) free
    g = mn.OccupancyGrid.from_ros(_write_map(tmp_path, [[205, 0]], free=0.25))
    assert g.occupied.tolist() == [[False, True]]


def test_loader_negate_and_origin(tmp_path):
    # negate: p = g / 255: 255 -> occupied, 0 -> free, 205 -> 0.804 occupied, 40 -> 0.157 free, 100 -> unknown
    path = _write_map(tmp_path, [[255, 0, 205], [40, 100, 0]], negate=1, origin=(-3.0, 2.5, 0.0))
    g = mn.OccupancyGrid.from_ros(path)
    assert g.occupied.tolist() == [[False, True, False], [True, False, True]]
    assert g.origin.tolist() == [-3.0, 2.5] and g.resolution == 0.5
    # cell (row 1, col 0) - the top-left pixel - spans x in [-3, -2.5], y in [3, 3.5]
    assert g.distance(np.array([-2.75, 3.25])) < 0
    assert g.describe(0).startswith("occupied cell (row 0, col 1) at x in [-2.5, -2], y in [2.5, 3]")


def test_loader_scale_mode(tmp_path):
    # scale: only > occupied_thresh is 100 and < free_thresh is 0; 1..99 are neither
    g = mn.OccupancyGrid.from_ros(_write_map(tmp_path, PIX, mode="scale"), unknown="free")
    assert g.occupied.tolist() == [[True, False, False, False], [True, False, False, False]]
    g2 = mn.OccupancyGrid.from_ros(_write_map(tmp_path, PIX, mode="scale"))
    assert g2.occupied.tolist() == [[True, True, False, True], [True, False, True, False]]


def test_loader_raw_mode(tmp_path):
    # raw: the value is the pixel; 0 free, 100 occupied, any other value unknown
    pix = [[0, 100, 101], [254, 0, 100]]
    g = mn.OccupancyGrid.from_ros(_write_map(tmp_path, pix, mode="raw"))
    assert g.occupied.tolist() == [[True, False, True], [False, True, True]]
    g2 = mn.OccupancyGrid.from_ros(_write_map(tmp_path, pix, mode="raw"), unknown="free")
    assert g2.occupied.tolist() == [[False, False, True], [False, True, False]]
    # with negate, raw values are 255 - pixel
    g3 = mn.OccupancyGrid.from_ros(
        _write_map(tmp_path, [[255, 155, 0]], mode="raw", negate=1), unknown="free"
    )
    assert g3.occupied.tolist() == [[False, True, False]]


def test_loader_png_with_alpha(tmp_path):
    # trinary averages alpha in (map_server does): (0 + 255) / 2 = 127.5 -> p = 0.5: unknown
    la = np.zeros((1, 3, 2), np.uint8)
    la[0, 0] = (0, 255)
    la[0, 1] = (254, 255)
    la[0, 2] = (0, 0)
    path = _write_map(tmp_path, la, ext="png", pil_mode="LA")
    assert mn.OccupancyGrid.from_ros(path, unknown="free").occupied.tolist() == [[False, False, True]]
    # scale averages the colour only: black is occupied whatever its alpha
    path = _write_map(tmp_path, la, ext="png", pil_mode="LA", mode="scale")
    assert mn.OccupancyGrid.from_ros(path, unknown="free").occupied.tolist() == [[True, False, True]]
    rgb = np.array([[[255, 255, 255], [0, 0, 30], [250, 250, 250]]], np.uint8)
    path = _write_map(tmp_path, rgb, ext="png")
    assert mn.OccupancyGrid.from_ros(path).occupied.tolist() == [[False, True, False]]


def test_write_ros_round_trips(tmp_path):
    cells = np.array([[0, 100, -1], [100, 0, 0]])
    path = mn.geometry.maps.write_ros(tmp_path / "w.yaml", cells, 0.05, (1.0, -2.0))
    g = mn.OccupancyGrid.from_ros(path, unknown="free")
    assert g.occupied.tolist() == (cells == 100).tolist()
    assert g.origin.tolist() == [1.0, -2.0] and g.resolution == 0.05
    assert (tmp_path / "w.pgm").read_bytes().startswith(b"P5")


def test_loader_missing_files(tmp_path):
    with pytest.raises(MapFileError, match="nope.yaml") as info:
        mn.OccupancyGrid.from_ros(tmp_path / "nope.yaml")
    assert isinstance(info.value, FileNotFoundError) and isinstance(info.value, ValueError)
    assert isinstance(info.value, MininavError) and info.value.filename.endswith("nope.yaml")
    path = _write_map(tmp_path, PIX)
    (tmp_path / "m.pgm").unlink()
    with pytest.raises(MapFileError, match=r"'m.pgm' named by .*m.yaml") as info:
        mn.OccupancyGrid.from_ros(path)
    assert info.value.filename == str(tmp_path / "m.pgm")


def test_a_missing_map_file_is_named_once(tmp_path):
    """``FileNotFoundError`` prints its filename itself: the message must not name it again."""
    missing = tmp_path / "nope.yaml"
    with pytest.raises(MapFileError, match="map YAML file not found") as info:
        mn.OccupancyGrid.from_ros(missing)
    assert str(info.value).count(str(missing)) == 1, str(info.value)
    path = _write_map(tmp_path, PIX)
    (tmp_path / "m.pgm").unlink()
    with pytest.raises(MapFileError, match="not found") as info:
        mn.OccupancyGrid.from_ros(path)
    assert str(info.value).count(str(tmp_path / "m.pgm")) == 1, str(info.value)
    assert str(info.value).count(str(path)) == 1, str(info.value)


@pytest.mark.parametrize(
    "kwargs, extra, match",
    [
        (dict(occ=0.1, free=0.5), "", "bad thresholds"),
        (dict(occ=1.5, free=0.1), "", "bad thresholds"),
        (dict(mode="ternary"), "", "mode must be one of trinary, scale, raw"),
        (dict(origin=(0.0, 0.0, 0.3)), "", "yaw"),
        (dict(negate=2), "", "negate must be 0 or 1"),
    ],
)
def test_loader_bad_fields_name_the_file(tmp_path, kwargs, extra, match):
    path = _write_map(tmp_path, PIX, extra=extra, **kwargs)
    with pytest.raises(InvalidArgumentError, match=match) as info:
        mn.OccupancyGrid.from_ros(path)
    assert "m.yaml" in str(info.value) and isinstance(info.value, ValueError)


def test_loader_missing_field_and_bad_image(tmp_path):
    path = tmp_path / "a.yaml"
    path.write_text("image: a.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nfree_thresh: 0.2\n")
    with pytest.raises(InvalidArgumentError, match="a.yaml: the map YAML has no 'occupied_thresh'"):
        mn.OccupancyGrid.from_ros(path)
    path.write_text(
        "image: a.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nfree_thresh: 0.2\noccupied_thresh: 0.6\n"
    )
    (tmp_path / "a.pgm").write_text("not an image")
    with pytest.raises(InvalidArgumentError, match="cannot read the image"):
        mn.OccupancyGrid.from_ros(path)
    with pytest.raises(InvalidArgumentError, match="unknown must be"):
        mn.OccupancyGrid.from_ros(path, unknown="maybe")


def test_polygon_scalar_fast_path_is_exact_with_many_overlapping_polygons():
    rng = np.random.default_rng(5)
    polys = [
        c + np.array([[0, 0], [1.2, 0.1], [1.0, 1.3], [-0.2, 0.9]]) for c in rng.uniform(0, 6, size=(40, 2))
    ]
    P = mn.Polygons(polys)
    assert P._buckets is not None  # 160 edges: scalar queries go through the buckets
    Z = rng.uniform(-1, 8, size=(1500, 2))
    batch = P.distance(Z)
    scalar = np.array([P.distance(z) for z in Z])
    assert np.array_equal(batch, scalar)
    ref = polygon_exact(polys, Z)
    out = ref > 0
    assert np.all(scalar[out] <= ref[out] + 1e-12) and np.all(np.abs(scalar - ref) <= 1.5e-4)


def test_polygon_batches_through_the_buckets_match_the_reference():
    rng = np.random.default_rng(8)
    polys = [c + np.array([[0, 0], [0.9, 0.2], [0.5, 1.1]]) for c in rng.uniform(0, 5, size=(30, 2))]
    P = mn.Polygons(polys)
    Z = rng.uniform(-0.5, 6.5, size=(4000, 2))  # mostly inside the bucket grid, some outside
    d = P.distance(Z)
    ref = polygon_exact(polys, Z)
    out = ref > 0
    assert np.all(d[out] <= ref[out] + 1e-12) and np.all(np.abs(d - ref) <= 1.5e-4)


def test_many_circles_answer_a_scalar_query_through_buckets_exactly():
    rng = np.random.default_rng(9)
    c = mn.Circles(rng.uniform(0, 20, size=(300, 2)), rng.uniform(0.05, 1.0, 300))
    assert c._buckets is not None
    Z = rng.uniform(-3, 23, size=(3000, 2))
    ref = np.min(np.linalg.norm(Z[:, None] - c.centers[None], axis=2) - c.radii[None], axis=1)
    assert np.allclose([c.distance(z) for z in Z], ref, atol=1e-12, rtol=0)
