"""Tests of the thesis' named curves (vfnav.curves._library) and the block letters."""

from __future__ import annotations

import numpy as np
import pytest

from vfnav.curves._library import CURVES, LETTERS, MIN_LETTER_POINTS, CurveSpec, letter, names

TWO_PI = 2.0 * np.pi

#: Central-difference step in s and t. Truncation error h^2/6 |f'''| ~ 2e-11 |f'''| and
#: rounding error eps |f| / h ~ 2e-11 |f| are both far below FD_RTOL.
FD_STEP = 1e-5
#: Relative tolerance of a central difference against the analytic derivative, relative to
#: the largest magnitude of the derivative on the samples: the largest fourth derivative
#: (ripple, A w^4 = 259) gives a truncation error ~1e-8 relative, with margin.
FD_RTOL = 1e-7
#: Closure and known points: the formulas are sums of a few sines and cosines of
#: magnitude <= ~300, each correct to a few ulps.
EXACT_ATOL = 1e-12

#: Non-default parameter sets used by the scenarios (and a few more), on top of defaults.
PARAM_CASES = [(name, None) for name in sorted(CURVES)] + [
    ("ellipse", {"a": 1.7, "b": 1.0}),
    ("ellipse", {"a": 8.0, "b": 12.0, "center_x": -1.0, "center_y": 2.0}),
    ("lemniscate", {"a": 4.0, "b": 0.8}),
    ("knot", {"scale": 1.5, "offset_z": 2.0}),
    ("ripple_circle", {"radius": 3.0, "amplitude": 0.5, "frequency": 4.0, "height": 1.0}),
    ("circle", {"radius": 2.5, "center_x": 1.0, "center_y": -1.0}),
    ("saddle", {"c1": 4.0, "c2": 6.0, "w1": 0.3, "w2": 0.2}),
]
TIMES = (0.0, 7.3, 41.0)
S = np.linspace(0.0, TWO_PI, 97)


def _fd_s(f, s, t, p):
    return (f(s + FD_STEP, t, p) - f(s - FD_STEP, t, p)) / (2 * FD_STEP)


def _fd_t(f, s, t, p):
    return (f(s, t + FD_STEP, p) - f(s, t - FD_STEP, p)) / (2 * FD_STEP)


def _close(fd, exact):
    scale = max(1.0, float(np.max(np.abs(exact))))
    np.testing.assert_allclose(fd, exact, rtol=0, atol=FD_RTOL * scale)


# ------------------------------------------------------------------------- registry
def test_names_sorted_and_registry_shape():
    assert names() == sorted(CURVES)
    assert set(names()) >= {"circle", "ellipse", "knot", "ripple_circle", "eight", "saddle",
                            "espcopter", "trefoil", "lemniscate"}
    for name, spec in CURVES.items():
        assert isinstance(spec, CurveSpec)
        assert spec.name == name
        assert spec.description and "\n" not in spec.description
        assert spec.closed
        assert spec.interval == (0.0, TWO_PI)
        assert spec.time_varying == (name == "saddle")
        with pytest.raises(TypeError):
            spec.defaults["x"] = 1.0  # read-only
        for f in (spec.r, spec.dr, spec.d2r, spec.d3r, spec.dr_dt, spec.d2r_dsdt):
            assert f(S, 0.0, None).shape == (S.size, spec.dim)
            assert f(S).shape == (S.size, spec.dim)  # t and params default


def test_description_cites_equation():
    eq = {"knot": "5.2", "ripple_circle": "5.3", "eight": "5.5", "saddle": "5.6",
          "espcopter": "5.7", "trefoil": "5.8", "lemniscate": "5.10", "ellipse": "3.3.1"}
    for name, ref in eq.items():
        assert ref in CURVES[name].description


def test_defaults_are_thesis_values():
    assert dict(CURVES["eight"].defaults) == {"c1": 6.0, "c2": 3.0, "c3": 1.0, "h0": 5.0}
    assert dict(CURVES["saddle"].defaults) == {
        "c1": 5.0, "c2": 5.0, "c3": 3.5, "w1": 0.05, "w2": 0.025, "h0": 7.0}
    assert dict(CURVES["ellipse"].defaults)["a"] == 2.0
    assert dict(CURVES["ellipse"].defaults)["b"] == 1.2
    assert dict(CURVES["lemniscate"].defaults) == {"a": 4.0, "b": 1.5}
    assert CURVES["ripple_circle"].defaults["frequency"] == 6.0


def test_batching_any_shape():
    spec = CURVES["knot"]
    s = np.linspace(0, 1, 12).reshape(3, 4)
    assert spec.r(s).shape == (3, 4, 3)
    np.testing.assert_array_equal(spec.r(s).reshape(12, 3), spec.r(s.ravel()))
    assert spec.r(0.5).shape == (3,)


# ---------------------------------------------------------------------- derivatives
@pytest.mark.parametrize(("name", "params"), PARAM_CASES)
def test_s_derivatives_match_finite_differences(name, params):
    spec = CURVES[name]
    p = spec.resolve(params)
    for t in TIMES:
        _close(_fd_s(spec.r, S, t, p), spec.dr(S, t, p))
        _close(_fd_s(spec.dr, S, t, p), spec.d2r(S, t, p))
        _close(_fd_s(spec.d2r, S, t, p), spec.d3r(S, t, p))


@pytest.mark.parametrize(("name", "params"), PARAM_CASES)
def test_t_derivatives_match_finite_differences(name, params):
    spec = CURVES[name]
    p = spec.resolve(params)
    for t in TIMES:
        dr_dt = spec.dr_dt(S, t, p)
        d2 = spec.d2r_dsdt(S, t, p)
        _close(_fd_t(spec.r, S, t, p), dr_dt)
        _close(_fd_t(spec.dr, S, t, p), d2)  # d/dt of dr/ds
        _close(_fd_s(spec.dr_dt, S, t, p), d2)  # d/ds of dr/dt
        if not spec.time_varying:
            assert np.all(dr_dt == 0.0) and np.all(d2 == 0.0)
            np.testing.assert_array_equal(spec.r(S, t, p), spec.r(S, 0.0, p))


def test_saddle_moves():
    spec = CURVES["saddle"]
    assert np.max(np.abs(spec.dr_dt(S, 3.0))) > 0.1
    assert not np.allclose(spec.r(S, 0.0), spec.r(S, 20.0))


@pytest.mark.parametrize(("name", "params"), PARAM_CASES)
def test_closed_curves_close_with_their_derivatives(name, params):
    spec = CURVES[name]
    s0, s1 = spec.interval
    ends = np.array([s0, s1])
    for t in TIMES:
        for f in (spec.r, spec.dr, spec.d2r, spec.d3r, spec.dr_dt, spec.d2r_dsdt):
            a, b = f(ends, t, params)
            scale = max(1.0, float(np.max(np.abs(a))))
            np.testing.assert_allclose(a, b, rtol=0, atol=EXACT_ATOL * scale)


# ------------------------------------------------------------------- thesis values
def _r(name, s, t=0.0, params=None):
    return CURVES[name].r(np.atleast_1d(np.asarray(s, dtype=float)), t, params)


def test_known_points():
    pi = np.pi
    cases = [
        ("knot", 0.0, [0.0, -1.0, 0.0]),  # (5.2)
        ("knot", pi / 2, [1.0, 2.0, 1.0]),
        ("ripple_circle", 0.0, [2.0, 0.0, 0.2]),  # (5.3)
        ("ripple_circle", pi / 6, [np.sqrt(3.0), 1.0, -0.2]),
        ("eight", 0.0, [6.0, 0.0, 5.0]),  # (5.5)
        ("eight", pi / 2, [0.0, 0.0, 6.0]),
        ("eight", pi / 4, [6 / np.sqrt(2.0), 3.0, 5 + 1 / np.sqrt(2.0)]),
        ("espcopter", 0.0, [-1.5, 0.1, 0.6]),  # (5.7)
        ("espcopter", pi / 4, [-1.2 / np.sqrt(2.0) - 0.3, 0.85, 0.6]),
        ("trefoil", 0.0, [2.0, 0.0]),  # (5.8)
        ("lemniscate", 0.0, [4.0, 0.0]),  # (5.10)
        ("lemniscate", pi, [-4.0, 0.0]),
        ("ellipse", pi / 2, [0.0, 1.2]),
        ("circle", pi, [-1.0, 0.0]),
    ]
    for name, s, want in cases:
        np.testing.assert_allclose(_r(name, s)[0], want, rtol=0, atol=EXACT_ATOL, err_msg=name)


def test_saddle_known_points():
    # (5.6) at t = 0: no rotation, full height h0 + c3 = 10.5 at s = 0.
    np.testing.assert_allclose(_r("saddle", 0.0)[0], [5.0, 0.0, 10.5], atol=EXACT_ATOL)
    np.testing.assert_allclose(_r("saddle", np.pi / 2)[0], [0.0, 5.0, 7.0], atol=EXACT_ATOL)
    # At w1 t = pi/2 the curve has turned a quarter about z, and w2 t = pi/4.
    t = (np.pi / 2) / 0.05
    np.testing.assert_allclose(
        _r("saddle", 0.0, t)[0], [0.0, 5.0, 7.0 + 3.5 * np.cos(np.pi / 4)], atol=1e-11
    )  # t ~ 31 amplifies rounding of w1 t by 30: still ~1e-14 in the angle


def test_lemniscate_extents_are_a_and_b():
    # (5.10): a and b are half the extents in x1 and x2 (Section 5.3.2.2).
    s = np.linspace(0, TWO_PI, 200001)
    for a, b in ((4.0, 1.5), (4.0, 0.8)):
        P = _r("lemniscate", s, params={"a": a, "b": b})
        assert np.max(np.abs(P[:, 0])) == pytest.approx(a, abs=1e-12)
        # dense sampling misses the maximum by O(ds^2) ~ 1e-9 of b
        assert np.max(np.abs(P[:, 1])) == pytest.approx(b, rel=1e-8)


def test_self_intersections_of_trefoil_lemniscate_espcopter():
    pi = np.pi
    # Trefoil (5.8): a triple point at the origin, s = pi/3, pi, 5 pi/3 ("it intersects itself
    # 3 times" at its centre, Section 5.3.1.2).
    np.testing.assert_allclose(_r("trefoil", [pi / 3, pi, 5 * pi / 3]), 0.0, atol=EXACT_ATOL)
    # Lemniscate (5.10): crossing at the origin, s = pi/2 and 3 pi/2.
    np.testing.assert_allclose(_r("lemniscate", [pi / 2, 3 * pi / 2]), 0.0, atol=EXACT_ATOL)
    # (5.7) as printed: sin 2s makes a planar figure eight through [x0, y0, h0] twice.
    a, b = _r("espcopter", [pi / 2, 3 * pi / 2])
    np.testing.assert_allclose(a, b, atol=EXACT_ATOL)
    np.testing.assert_allclose(a, [-0.3, 0.1, 0.6], atol=EXACT_ATOL)


def _far_pair_min_distance(name, m=2000, gap=1.0, params=None):
    """Smallest distance between samples whose parameters differ by more than ``gap`` (mod 2 pi).

    The gap must exceed the parameter span over which a strand stays closer to itself than
    to another strand: with speeds >= 3.9 (knot, eight), points 1 rad apart on one strand
    are >= ~3 apart, more than the distances between strands measured here.
    """
    s = np.linspace(0, TWO_PI, m, endpoint=False)
    P = _r(name, s, params=params)
    d = np.linalg.norm(P[:, None, :] - P[None, :, :], axis=-1)
    ds = np.abs(s[:, None] - s[None, :])
    ds = np.minimum(ds, TWO_PI - ds)
    return float(np.min(d[ds > gap]))


def test_knot_does_not_intersect_itself():
    # The strands of the knot (5.2) pass 1.214 apart (s ~ 1.93 and 4.35); 0.1 is a
    # tenth of that, far above the sampling error (spacing ~0.02 at speed <= 6.5).
    assert _far_pair_min_distance("knot") > 0.1
    assert _far_pair_min_distance("knot", params={"scale": 0.5}) > 0.05


def test_eight_tube_does_not_touch_itself():
    # (5.5): the branches pass 2 m apart in z at the centre of the eight, so the invariant
    # tube of radius 0.893 m (5.4) does not meet itself (Section 5.2.3.1). The sampled
    # minimum over-estimates the true one by at most the sampling error (~1e-5 here).
    assert _far_pair_min_distance("eight") == pytest.approx(2.0, abs=1e-3)
    assert _far_pair_min_distance("eight") > 2 * 0.893
    # the sampled trefoil, by contrast, crosses itself
    assert _far_pair_min_distance("trefoil") < 1e-2


# ------------------------------------------------------------------------ validation
def test_unknown_parameter_is_a_type_error_naming_it():
    with pytest.raises(TypeError, match="`bogus`"):
        CURVES["eight"].r(S, 0.0, {"bogus": 1.0})
    with pytest.raises(TypeError, match="`a`"):
        CURVES["trefoil"].dr(S, 0.0, {"a": 1.0})
    with pytest.raises(TypeError, match="`c1`"):
        CURVES["lemniscate"].resolve({"c1": 1.0})


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, "x"])
def test_non_finite_parameter_is_a_value_error(bad):
    with pytest.raises(ValueError, match=r"params\['c1'\]"):
        CURVES["eight"].r(S, 0.0, {"c1": bad})


def test_other_checks():
    with pytest.raises(ValueError, match="> 0"):
        CURVES["ellipse"].resolve({"a": -1.0})
    with pytest.raises(ValueError, match="integer"):
        CURVES["ripple_circle"].resolve({"frequency": 6.5})
    with pytest.raises(ValueError, match="`params`"):
        CURVES["eight"].resolve([("c1", 1.0)])
    with pytest.raises(ValueError, match="`s`"):
        CURVES["eight"].r([0.0, np.nan])
    with pytest.raises(ValueError, match="`t`"):
        CURVES["saddle"].r(S, np.inf)
    assert CURVES["eight"].resolve({"c1": 2}) == {"c1": 2.0, "c2": 3.0, "c3": 1.0, "h0": 5.0}
    assert CURVES["eight"].resolve() == dict(CURVES["eight"].defaults)


# --------------------------------------------------------------------------- letters
#: The letter points are equally spaced in arc length; on a fillet of radius
#: rho = 0.05 height a chord of arc ds is shorter by (ds/rho)^2/24 relative, at most
#: 5.5e-4 for the longest outline (G, ds = 5.7e-3 height); straight parts are exact.
SPACING_RSPREAD = 1e-3


def _segments_cross(P: np.ndarray) -> bool:
    """True when two non-adjacent edges of the closed polygon P touch or cross."""
    A, B = P, np.roll(P, -1, axis=0)
    n = len(P)

    def orient(p, q, r):
        return ((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    a, b = A[:, None, :], B[:, None, :]
    c, d = A[None, :, :], B[None, :, :]
    o1, o2 = orient(a, b, c), orient(a, b, d)
    o3, o4 = orient(c, d, a), orient(c, d, b)
    proper = (o1 * o2 < 0) & (o3 * o4 < 0)

    def on_seg(p, q, r):  # r on segment pq, given collinear
        return ((np.minimum(p[..., 0], q[..., 0]) <= r[..., 0])
                & (r[..., 0] <= np.maximum(p[..., 0], q[..., 0]))
                & (np.minimum(p[..., 1], q[..., 1]) <= r[..., 1])
                & (r[..., 1] <= np.maximum(p[..., 1], q[..., 1])))

    touch = (((o1 == 0) & on_seg(a, b, c)) | ((o2 == 0) & on_seg(a, b, d))
             | ((o3 == 0) & on_seg(c, d, a)) | ((o4 == 0) & on_seg(c, d, b)))
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    gap = np.abs(i - j)
    non_adjacent = (gap > 1) & (gap < n - 1)
    return bool(np.any((proper | touch) & non_adjacent))


def test_segment_crossing_helper():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    bowtie = np.array([[0, 0], [1, 1], [1, 0], [0, 1]], dtype=float)
    assert not _segments_cross(square)
    assert _segments_cross(bowtie)


def test_letters_tuple():
    assert LETTERS == ("U", "F", "M", "G")


@pytest.mark.parametrize("ch", LETTERS)
@pytest.mark.parametrize("height", [1.0, 2.5])
def test_letter_outline(ch, height):
    P = letter(ch, height=height)
    assert P.shape == (1000, 2)
    assert np.all(np.isfinite(P))
    seg = np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1)  # includes the closing edge
    assert seg.min() > 0  # no repeated points, last != first
    assert (seg.max() - seg.min()) / seg.mean() < SPACING_RSPREAD
    assert not _segments_cross(P)
    area = 0.5 * np.sum(P[:, 0] * np.roll(P[:, 1], -1) - np.roll(P[:, 0], -1) * P[:, 1])
    assert area > 0  # counter-clockwise
    # The flat bottom, left and top edges are interpolated between equal coordinates, so the
    # bounding box is exact up to one rounding of the final scaling.
    lo, hi = P.min(axis=0), P.max(axis=0)
    np.testing.assert_allclose(lo, [0.0, 0.0], atol=1e-15 * height)
    assert hi[1] - lo[1] == pytest.approx(height, abs=1e-14 * height)
    assert 0.5 * height < hi[0] <= 1.0 * height  # a block letter's width


def test_letter_scales_and_other_counts():
    np.testing.assert_allclose(letter("M", height=3.0), 3.0 * letter("M"), rtol=1e-15)
    P = letter("G", n_points=MIN_LETTER_POINTS)
    assert P.shape == (MIN_LETTER_POINTS, 2)
    assert not _segments_cross(P)
    assert letter("U", n_points=np.int64(500)).shape == (500, 2)


def test_letter_filleted_area():
    # U at height 1 is 0.8 x 1 minus the 0.4 x 0.8 notch = 0.48, less the fillets' corners:
    # each corner changes the area by (1 - pi/4) rho^2 ~ 5e-4; 4 convex and 2 concave corners.
    P = letter("U", n_points=5000)
    area = 0.5 * np.sum(P[:, 0] * np.roll(P[:, 1], -1) - np.roll(P[:, 0], -1) * P[:, 1])
    corner = (1 - np.pi / 4) * 0.05**2
    # inscribed polygon loses ~ (perimeter of fillets) * sagitta ~ 1e-6
    assert area == pytest.approx(0.48 - 6 * corner + 2 * corner, abs=1e-5)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"ch": "X"}, "`ch`"),
        ({"ch": "u"}, "`ch`"),
        ({"ch": "U", "n_points": 10}, "`n_points`"),
        ({"ch": "U", "n_points": 1000.0}, "`n_points`"),
        ({"ch": "U", "n_points": True}, "`n_points`"),
        ({"ch": "U", "height": 0.0}, "`height`"),
        ({"ch": "U", "height": np.nan}, "`height`"),
    ],
)
def test_letter_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        letter(**kwargs)
