"""Bad inputs end in a clear GraspsimError, a documented GraspsimWarning, or the right value
(docs/errors.md). One test per row of the issue, then parametrised extra cases."""

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

import graspsim as g
from graspsim import errors
from graspsim.cli import main
from graspsim.objects import builtin_object

ROOT = Path(__file__).resolve().parents[1]
BOX = trimesh.creation.box((0.1, 0.06, 0.04))
OWS = g.ObjectWrenchSpace.from_mesh(BOX)
SQUARE = g.ObjectWrenchSpace.from_polygon([(0, 0), (0.04, 0), (0.04, 0.04), (0, 0.04)])
ROOK_POINTS = ([0.013871594, 0.000492909, 0.043439919], [-0.013209239, 0.004457994, 0.043364663],
               [-0.012874013, -0.005030481, 0.043240027])


def box_grasp(mu=0.5, force=1.0):
    """One finger against two on the box's x faces: force closure."""
    return [g.Contact([-0.05, 0, 0], [-1, 0, 0], mu, force), g.Contact([0.05, -0.02, 0], [1, 0, 0], mu, force),
            g.Contact([0.05, 0.02, 0], [1, 0, 0], mu, force)]


def top_grasp(force=1.0):
    """Three fingers on the box's top face: not force closure (M < 0)."""
    return [g.Contact([x, 0.0, 0.02], [0, 0, 1], 0.3, force) for x in (-0.03, 0.0, 0.03)]


def quiet(f, *args, **kwargs):
    """``f(*args, **kwargs)`` with every warning turned into an error (none may be raised)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return f(*args, **kwargs)


def run_cli(capsys, *argv):
    rc = main(["measure", *map(str, argv)])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


# ------------------------------------------------------------------ row 1: normals
@pytest.mark.parametrize("measure", ["grasp_quality", "resistibility", "reference_quality", "inscribed_ball",
                                     "gws_volume", "is_force_closure"])
def test_inward_normal_is_an_error_everywhere_the_surface_is_known(measure):
    cs = box_grasp()
    cs[1] = cs[1].replace(normal=[-1, 0, 0])  # one inward
    with pytest.raises(errors.InwardNormalError) as exc:
        getattr(g, measure)(OWS, cs)
    msg = str(exc.value)
    assert "contact 2" in msg and "[-1.0, 0.0, 0.0]" in msg and "[1.0, 0.0, 0.0]" in msg  # both normals
    assert "into the object" in msg and "accepted" in msg and "Contact.on_surface" in msg


def test_all_inward_and_tangent_normals_are_errors_even_without_the_distance_check():
    inward = [c.replace(normal=-c.normal) for c in box_grasp()]
    with pytest.raises(errors.InwardNormalError, match="contact 1"):
        g.grasp_quality(OWS, inward, surface_tol=float("inf"))
    tangent = box_grasp()
    tangent[0] = tangent[0].replace(normal=[0, 1, 0])
    with pytest.raises(errors.InwardNormalError, match="tangent"):
        g.grasp_quality(OWS, tangent, surface_tol=float("inf"))


def test_a_normal_beyond_the_tolerance_warns_naming_both_normals_and_is_used():
    cs = box_grasp()
    tilted = [-math.cos(math.radians(40)), math.sin(math.radians(40)), 0.0]
    cs[0] = cs[0].replace(normal=tilted)
    with pytest.warns(errors.NormalMismatchWarning, match=r"contact 1 .*40\.0 deg .*\[-1\.0, 0\.0, 0\.0\]"):
        q = g.grasp_quality(OWS, cs)
    # the given normal is used: the same value as with the check silenced
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert q.value == g.grasp_quality(OWS, cs).value
    # within the tolerance: silent
    cs[0] = cs[0].replace(normal=[-math.cos(math.radians(20)), math.sin(math.radians(20)), 0.0])
    quiet(g.grasp_quality, OWS, cs)


def test_normals_on_edges_and_vertices_use_the_normal_cone():
    cs = box_grasp()
    # the bisector at an edge of the box and the diagonal at a corner are between the faces' normals
    quiet(g.grasp_quality, OWS, [g.Contact([-0.05, 0.03, 0.0], [-1, 1, 0], 0.5)] + cs[1:])
    quiet(g.grasp_quality, OWS, [g.Contact([-0.05, 0.03, 0.02], [-1, 1, 1], 0.5)] + cs[1:])
    # one leaving the cone by 35.3 deg at that corner warns
    with pytest.warns(errors.NormalMismatchWarning, match="corner"):
        g.grasp_quality(OWS, [g.Contact([-0.05, 0.03, 0.02], [-1, 1, -1], 0.5)] + cs[1:])


def test_normals_taken_from_the_surface():
    pts = [c.point for c in box_grasp()]
    cs = [g.Contact.on_surface(OWS, p + [0, 0, 0], 0.5) for p in pts]
    assert all(np.array_equal(c.normal, e.normal) for c, e in zip(cs, box_grasp()))
    assert quiet(g.grasp_quality, OWS, cs).value == pytest.approx(g.grasp_quality(OWS, box_grasp()).value, rel=1e-12)
    with pytest.raises(errors.ContactOffSurfaceError, match="surface_tol"):
        g.Contact.on_surface(OWS, [-0.06, 0, 0])
    c = g.Contact.on_surface(SQUARE, [0.02, -1e-7])
    assert np.allclose(c.point, [0.02, 0]) and np.allclose(c.normal, [0, -1])


def test_surface_normals_of_random_grasps_pass_silently():
    from grasps import grasp_cases

    for name, mesh, cs, s in grasp_cases(12, seed=3):
        quiet(g.grasp_quality, g.ObjectWrenchSpace.from_mesh(mesh), cs, s)


def test_cli_grasp_with_one_flipped_normal_is_an_error(tmp_path, capsys):
    rook = g.ObjectWrenchSpace.from_mesh(builtin_object("rook", "coarse"))
    n = g.Contact.on_surface(rook, ROOK_POINTS[0]).normal
    text = (ROOT / "scenarios" / "grasp_rook.toml").read_text()
    text = text.replace('"../assets/', f'"{ROOT}/assets/')
    text = text.replace('name = "finger 1"\n', f'name = "finger 1"\nnormal = {(-n).tolist()}\n', 1)
    f = tmp_path / "flipped.toml"
    f.write_text(text)
    rc, out, err = run_cli(capsys, f)
    assert rc == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and str(f) in err and "contact 1" in err and "into the object" in err


# ------------------------------------------------------------------ row 2: winding
def flip_faces(mesh, idx):
    f = np.array(mesh.faces)
    f[idx] = f[idx][:, ::-1]
    return trimesh.Trimesh(np.array(mesh.vertices), f, process=False)


def test_rook_with_100_flipped_faces_gives_the_same_measure():
    rook = builtin_object("rook", "coarse")
    bad = flip_faces(rook, np.random.default_rng(0).choice(len(rook.faces), 101, replace=False))
    assert not bad.is_winding_consistent
    good = g.ObjectWrenchSpace.from_mesh(rook)
    with pytest.warns(errors.WindingRepairedWarning, match="101 of 1000 faces"):
        fixed = g.ObjectWrenchSpace.from_mesh(bad)
    assert np.array_equal(fixed.face_normals, good.face_normals)
    cs = [g.Contact.on_surface(good, p, 0.3) for p in ROOK_POINTS]
    a, b = g.grasp_quality(good, cs), g.grasp_quality(fixed, cs)
    assert a.force_closure and b.force_closure and a.value == b.value and a.value > 0
    assert not bad.is_winding_consistent  # the given mesh is left as it was


def test_box_with_4_flipped_faces_gives_the_same_map(tmp_path, capsys):
    bad = flip_faces(BOX, [1, 4, 7, 9])
    with pytest.warns(errors.WindingRepairedWarning, match="4 of 12"):
        fixed = g.ObjectWrenchSpace.from_mesh(bad)
    cs = box_grasp()
    r0, r1 = g.resistibility(OWS, cs), g.resistibility(fixed, cs)
    assert np.array_equal(r0.face, r1.face) and np.array_equal(r0.corner, r1.corner)
    # the scenario path (a mesh file) repairs it too, with the warning, one line at the CLI
    bad.export(tmp_path / "box.stl")
    BOX.export(tmp_path / "good.stl")  # STL stores float32: compare with the same mesh, correctly wound
    good = g.ObjectWrenchSpace.from_mesh(tmp_path / "good.stl")
    f = tmp_path / "g.toml"
    f.write_text('version = 1\n[object]\nmesh = "box.stl"\n[measure]\nfriction = 0.5\n'
                 + "".join(f"[[contacts]]\npoint = {c.point.tolist()}\n" for c in cs))
    rc, out, err = run_cli(capsys, f, "--json")
    assert rc == 0 and "warning" in err and "4 of 12 faces" in err
    import json

    want = g.grasp_quality(good, [g.Contact.on_surface(good, c.point, 0.5) for c in cs]).value
    assert json.loads(out)["measure"] == pytest.approx(want, rel=1e-12)


def test_a_body_wound_inward_among_others_is_turned_outward_but_a_cavity_is_kept():
    other = BOX.copy()
    other.apply_translation([1, 0, 0])
    inv = flip_faces(other, np.arange(12))
    two = trimesh.Trimesh(np.vstack([BOX.vertices, inv.vertices]), np.vstack([BOX.faces, inv.faces + 8]), process=False)
    with pytest.warns(errors.WindingRepairedWarning, match="1 of 2 bodies"):
        ows = g.ObjectWrenchSpace.from_mesh(two)
    centres = ows.vertices[ows.face_vertices].mean(axis=1)
    box_centre = np.where(centres[:, :1] > 0.5, [[1.0, 0, 0]], [[0.0, 0, 0]])
    assert np.all(np.einsum("ij,ij->i", ows.face_normals, centres - box_centre) > 0)  # all point out of their box
    inner = trimesh.creation.box((0.05, 0.03, 0.02))
    cavity = flip_faces(inner, np.arange(12))  # a cavity's outward normals point into it
    hollow = trimesh.Trimesh(np.vstack([BOX.vertices, cavity.vertices]), np.vstack([BOX.faces, cavity.faces + 8]),
                             process=False)
    ows = quiet(g.ObjectWrenchSpace.from_mesh, hollow)
    c = ows.vertices[ows.face_vertices[12:]].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", ows.face_normals[12:], c) < 0)


# ------------------------------------------------------------------ row 3: polygons
STAR = 0.05 * np.c_[np.cos(np.pi / 2 + 4 * np.pi * np.arange(5) / 5), np.sin(np.pi / 2 + 4 * np.pi * np.arange(5) / 5)]


@pytest.mark.parametrize("xy", [
    STAR,  # pentagram
    [(0, 0), (0.04, 0.02), (0.04, 0), (0, 0.03)],  # bowtie
    [(0, 0), (2, 0), (2, 2), (1, 2), (1, -1), (0, -1)],  # crossing loop
    [(0, 0), (1, 0), (0.5, 0.5), (1, 1), (0, 1), (0.5, 0.5)],  # touching itself at a vertex
    [(0, 0), (1, 0), (1, 1), (1, 0.5), (1, 1.5), (0, 1)],  # folding back along itself
])
def test_self_intersecting_polygons_are_errors(xy):
    with pytest.raises(errors.SelfIntersectingPolygonError, match="not simple.*accepted: a simple polygon"):
        g.ObjectWrenchSpace.from_polygon(xy)


def test_simple_polygons_are_still_accepted():
    from graspsim.shapes import SHAPES, make_shape

    for name in SHAPES:
        quiet(g.ObjectWrenchSpace.from_polygon, make_shape(name))
    quiet(g.ObjectWrenchSpace.from_polygon, [(0, 0), (0.5, 0), (1, 0), (1, 1), (0, 1)])  # a straight vertex
    quiet(g.ObjectWrenchSpace.from_polygon, [(0, 0), (0, 1), (1, 1), (1, 0)])  # clockwise


def test_self_intersecting_planar_scenario_is_a_cli_error(tmp_path, capsys):
    f = tmp_path / "bowtie.toml"
    f.write_text('version = 1\n[object]\npolygon = [[0, 0], [0.04, 0.02], [0.04, 0], [0, 0.03]]\n'
                 '[[contacts]]\npoint = [0.0, 0.01]\n')
    rc, out, err = run_cli(capsys, f)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "not simple" in err and str(f) in err


# ------------------------------------------------------------------ row 4: extreme forces
@pytest.mark.parametrize("scale", [1e-300, 1e-12, 1e-10, 1e20, 1e25, 1e300])
@pytest.mark.parametrize("grasp", [box_grasp, top_grasp])
def test_extreme_max_forces_scale_m_exactly(scale, grasp):
    base = g.grasp_quality(OWS, grasp())
    q = quiet(g.grasp_quality, OWS, grasp(force=scale))
    assert q.force_closure == base.force_closure
    assert q.value / scale == pytest.approx(base.value, rel=1e-12)
    assert q.helping_total / scale == pytest.approx(base.helping_total, rel=1e-12, abs=1e-300)
    if q.fatal is not None:
        assert np.allclose(q.fatal.force / scale, base.fatal.force, rtol=1e-12, atol=0)
    for h, h0 in zip(q.helping, base.helping):
        assert np.allclose(h.force / scale, h0.force, rtol=1e-12, atol=0)
    assert quiet(g.is_force_closure, OWS, grasp(force=scale)) == base.force_closure
    ball = quiet(g.inscribed_ball, OWS, grasp(force=scale))
    assert ball / scale == pytest.approx(g.inscribed_ball(OWS, grasp()), rel=1e-9)


@pytest.mark.parametrize("forces", [(7.3, 0.4, 2.2), (3e5, 1e5, 2e5), (2e-6, 5e-6, 1e-6)])
def test_moderate_forces_agree_with_the_reference_route(forces):
    for grasp in (box_grasp(), top_grasp()):
        cs = [c.replace(max_force=f) for c, f in zip(grasp, forces)]
        q, ref = g.grasp_quality(OWS, cs), g.reference_quality(OWS, cs)
        assert q.force_closure == ref.force_closure
        assert q.value == pytest.approx(ref.value, rel=1e-9)


def test_a_finger_with_a_negligible_force_is_left_out_with_a_warning():
    extra = g.Contact([0.0, 0.03, 0.0], [0, 1, 0], 0.5, 1e-12)
    with pytest.warns(errors.NegligibleForceWarning, match="contact.* 4 .*1e-12 N"):
        q = g.grasp_quality(OWS, box_grasp() + [extra])
    assert q.force_closure and q.value == g.grasp_quality(OWS, box_grasp()).value
    # the rest is not force closure: 0 is within the zero of W1, the grasp is marginal
    with pytest.warns(errors.NegligibleForceWarning):
        q = g.grasp_quality(OWS, top_grasp() + [extra.replace(point=[0.01, 0, -0.02], normal=[0, 0, -1])])
    assert q.value == 0.0 and math.copysign(1, q.value) == 1 and not q.force_closure
    # a small but resolvable finger counts: M grows with it (and agrees with the reference route)
    small = [extra.replace(point=[0.01, 0, -0.02], normal=[0, 0, -1], max_force=1e-3)]
    q, ref = quiet(g.grasp_quality, OWS, top_grasp() + small), g.reference_quality(OWS, top_grasp() + small)
    assert q.force_closure and q.value == pytest.approx(ref.value, rel=1e-9)


@pytest.mark.parametrize("route", ["resistibility", "reference_quality"])
def test_routes_without_normalisation_name_the_force_range(route):
    with pytest.raises(errors.InvalidForceError, match=r"outside \[1e-06, 1e\+06\] N"):
        getattr(g, route)(OWS, box_grasp(force=1e-10))


def test_a_far_torque_origin_gives_the_same_measure():
    far = OWS.with_origin([1e6, 0, 0])
    for grasp in (box_grasp(), top_grasp()):
        assert quiet(g.grasp_quality, far, grasp).value == pytest.approx(g.grasp_quality(OWS, grasp).value,
                                                                       rel=1e-12)
    with pytest.raises(errors.InvalidInputError, match="object sizes"):
        g.resistibility(far, box_grasp())


# ------------------------------------------------------------------ row 5: is_force_closure
@pytest.mark.parametrize("origin", [[np.nan, 0, 0], [0, np.inf, 0]])
def test_is_force_closure_with_a_non_finite_origin_is_an_error(origin):
    with pytest.warns(errors.GraspsimDeprecationWarning):
        with pytest.raises(errors.NonFiniteError, match="origin"):
            g.is_force_closure(box_grasp(), origin)
    with pytest.raises(errors.NonFiniteError, match="origin"):
        g.ObjectWrenchSpace.from_mesh(BOX, origin=origin)


def test_is_force_closure_takes_ows_and_contacts_like_the_others():
    assert quiet(g.is_force_closure, OWS, box_grasp()) is True
    assert quiet(g.is_force_closure, OWS, top_grasp(), 6) is False
    with pytest.warns(DeprecationWarning):
        assert g.is_force_closure(box_grasp(), OWS.origin) is True
    with pytest.raises(errors.ContactOffSurfaceError):
        g.is_force_closure(OWS, [box_grasp()[0].replace(point=[-0.06, 0, 0])] + box_grasp()[1:])


# ------------------------------------------------------------------ row 9: nested TOML
@pytest.mark.parametrize("value", ["[" * 3000 + "]" * 3000, "{a = " * 3000 + "1" + "}" * 3000])
def test_deeply_nested_toml_is_a_scenario_error(tmp_path, capsys, value):
    f = tmp_path / "deep.toml"
    f.write_text(f"version = 1\nx = {value}\n")
    with pytest.raises(errors.ScenarioError, match="nested too deeply"):
        from graspsim.scenario import load_scenario

        load_scenario(f)
    rc, out, err = run_cli(capsys, f)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "nested too deeply" in err


# ------------------------------------------------------------------ also
def test_balanced_grasps_that_are_not_force_closure_score_plus_zero():
    antipodal = [g.Contact([-0.05, 0, 0], [-1, 0, 0], 0.5), g.Contact([0.05, 0, 0], [1, 0, 0], 0.5)]
    collinear = antipodal + [g.Contact([0.05, 0, 0], [1, 0, 0], 0.5)]
    for cs, negatives in ((antipodal, ("w1", "full")), (collinear, ("w1",))):  # eq. 4 ("full"): 2 vs 1 finger
        for negative in negatives:
            q = g.grasp_quality(OWS, cs, negative=negative)
            assert q.value == 0.0 and math.copysign(1.0, q.value) == 1.0 and not q.force_closure
        ref = g.reference_quality(OWS, cs)
        assert ref.value == 0.0 and math.copysign(1.0, ref.value) == 1.0


def test_inscribed_ball_checks_contacts_against_the_surface():
    cs = box_grasp()
    cs[0] = cs[0].replace(point=[-0.06, 0, 0])
    with pytest.raises(errors.ContactOffSurfaceError, match="contact 1"):
        g.inscribed_ball(OWS, cs)
    assert g.inscribed_ball(OWS, cs, surface_tol=float("inf")) > 0


@pytest.mark.parametrize("kwargs", [dict(max_force="1"), dict(friction=True), dict(friction="0.3"),
                                    dict(max_force=np.bool_(True)), dict(friction=1j), dict(max_force=None),
                                    dict(point=["0", "0", "0"]), dict(point=[True, False, True]),
                                    dict(normal="up"), dict(point=None)])
def test_contact_rejects_non_real_types(kwargs):
    args = dict(point=[0, 0, 0], normal=[0, 0, 1], friction=0.3, max_force=1.0)
    args.update(kwargs)
    with pytest.raises(errors.InvalidTypeError, match="real number|numbers"):
        g.Contact(**args)


# ------------------------------------------------------------------ more bad inputs (API)
def _off(i, p):
    cs = box_grasp()
    cs[i] = cs[i].replace(point=p)
    return cs


def _mesh(v, f):
    return trimesh.Trimesh(v, f, process=False)


API_CASES = {
    "no contacts": (lambda: g.grasp_quality(OWS, []), errors.InvalidInputError, "at least one contact"),
    "a single Contact": (lambda: g.grasp_quality(OWS, box_grasp()[0]), errors.InvalidTypeError, "wrap"),
    "contacts None": (lambda: g.grasp_quality(OWS, None), errors.InvalidTypeError, "sequence"),
    "tuples for contacts": (lambda: g.grasp_quality(OWS, [([0, 0, 0], [0, 0, 1])]), errors.InvalidTypeError,
                            "graspsim.Contact"),
    "2D contacts on a mesh": (lambda: g.grasp_quality(OWS, [g.Contact([0, 0], [0, -1])]),
                              errors.DimensionMismatchError, "2D"),
    "3D contacts on a polygon": (lambda: g.grasp_quality(SQUARE, box_grasp()), errors.DimensionMismatchError, "3D"),
    "mixed dimensions": (lambda: g.grasp_quality(OWS, box_grasp()[:1] + [g.Contact([0, 0], [0, -1])]),
                         errors.DimensionMismatchError, "2D/3D"),
    "edges 0": (lambda: g.grasp_quality(OWS, box_grasp(), 0), errors.InvalidEdgesError, ">= 3"),
    "edges 2": (lambda: g.grasp_quality(OWS, box_grasp(), 2), errors.InvalidEdgesError, ">= 3"),
    "edges 8.0": (lambda: g.grasp_quality(OWS, box_grasp(), 8.0), errors.InvalidEdgesError, "integer"),
    "edges True": (lambda: g.grasp_quality(OWS, box_grasp(), True), errors.InvalidEdgesError, "integer"),
    "edges 10 million": (lambda: g.grasp_quality(OWS, box_grasp(), 10**7), errors.InvalidEdgesError, "at most"),
    "negative unknown": (lambda: g.grasp_quality(OWS, box_grasp(), negative="x"), errors.InvalidInputError, "w1"),
    "surface_tol NaN": (lambda: g.grasp_quality(OWS, box_grasp(), surface_tol=float("nan")),
                        errors.InvalidInputError, "surface_tol"),
    "surface_tol negative": (lambda: g.grasp_quality(OWS, box_grasp(), surface_tol=-1), errors.InvalidInputError,
                             "surface_tol"),
    "surface_tol string": (lambda: g.grasp_quality(OWS, box_grasp(), surface_tol="1"), errors.InvalidTypeError,
                           "surface_tol"),
    "a mesh for ows": (lambda: g.grasp_quality(BOX, box_grasp()), errors.InvalidTypeError, "ObjectWrenchSpace"),
    "off the surface": (lambda: g.grasp_quality(OWS, _off(0, [-0.06, 0, 0])), errors.ContactOffSurfaceError,
                        "0.01 m"),
    "inside the object": (lambda: g.grasp_quality(OWS, _off(0, [-0.04, 0, 0])), errors.ContactOffSurfaceError,
                          "from the surface"),
    "millimetres for metres": (lambda: g.grasp_quality(OWS, [g.Contact(c.point * 1000, c.normal) for c in box_grasp()]),
                               errors.ContactOffSurfaceError, "from the surface"),
    "a point at 1e300 m": (lambda: g.grasp_quality(OWS, _off(0, [-1e300, 0, 0]), surface_tol=float("inf")),
                           errors.InvalidInputError, "unit"),
    "friction 1e8": (lambda: g.Contact([0, 0, 0], [0, 0, 1], 1e8), errors.InvalidFrictionError, "at most 10000"),
    "NaN friction": (lambda: g.Contact([0, 0, 0], [0, 0, 1], float("nan")), errors.NonFiniteError, "finite"),
    "inf max_force": (lambda: g.Contact([0, 0, 0], [0, 0, 1], 0.3, float("inf")), errors.NonFiniteError, "finite"),
    "-0 max_force": (lambda: g.Contact([0, 0, 0], [0, 0, 1], 0.3, -0.0), errors.InvalidForceError, "> 0"),
    "point of shape (1, 3)": (lambda: g.Contact([[0, 0, 0]], [0, 0, 1]), errors.InvalidNormalError, "components"),
    "ragged point": (lambda: g.Contact([0, [0, 1], 0], [0, 0, 1]), errors.InvalidTypeError, "numbers"),
    "NaN origin": (lambda: g.ObjectWrenchSpace.from_mesh(BOX, origin=[np.nan, 0, 0]), errors.NonFiniteError,
                   "origin"),
    "2D origin on a mesh": (lambda: g.ObjectWrenchSpace.from_mesh(BOX, origin=[0, 0]), errors.InvalidInputError,
                            "3 components"),
    "origin a string": (lambda: g.ObjectWrenchSpace.from_mesh(BOX, origin="centroid"), errors.InvalidTypeError,
                        "origin"),
    "points mode None": (lambda: g.ObjectWrenchSpace.from_mesh(BOX, points=None), errors.InvalidInputError,
                         "exact"),
    "empty mesh": (lambda: g.ObjectWrenchSpace.from_mesh(trimesh.Trimesh()), errors.InvalidMeshError, "empty"),
    "zero-area faces only": (lambda: g.ObjectWrenchSpace.from_mesh(_mesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]],
                                                                         [[0, 1, 2]])),
                             errors.InvalidMeshError, "zero area"),
    "NaN vertex": (lambda: g.ObjectWrenchSpace.from_mesh(_mesh([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])),
                   errors.NonFiniteError, "non-finite"),
    "face index out of range": (lambda: g.ObjectWrenchSpace.from_mesh(_mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                                                                            [[0, 1, 5]])),
                                errors.InvalidMeshError, "index"),
    "mesh 1e60 m": (lambda: g.ObjectWrenchSpace.from_mesh(BOX.copy().apply_scale(1e60)), errors.InvalidMeshError,
                     "unit"),
    "contact 2 at 1e60 m (surface check off)": (
        lambda: g.grasp_quality(OWS, [box_grasp()[0], g.Contact([1e60, 0, 0], [1, 0, 0], 0.5, 1.0)] + box_grasp()[2:],
                                surface_tol=float("inf")),
        errors.InvalidInputError, "contact 2 has a coordinate of magnitude"),
    "mesh 1e-150 m": (lambda: g.ObjectWrenchSpace.from_mesh(BOX.copy().apply_scale(1e-150)),
                      errors.InvalidMeshError, "across"),
    "polygon of 2 points": (lambda: g.ObjectWrenchSpace.from_polygon([(0, 0), (1, 0)]), errors.InvalidPolygonError,
                            "3 points"),
    "polygon of booleans": (lambda: g.ObjectWrenchSpace.from_polygon([(True, False), (False, True), (True, True)]),
                            errors.InvalidPolygonError, "real numbers"),
    "polygon a string": (lambda: g.ObjectWrenchSpace.from_polygon("abc"), errors.InvalidPolygonError, "real"),
    "polygon one point repeated": (lambda: g.ObjectWrenchSpace.from_polygon([(1, 1)] * 4), errors.InvalidPolygonError,
                                   "extent"),
    "polygon on a line": (lambda: g.ObjectWrenchSpace.from_polygon([(0, 0), (1, 0), (2, 0)]),
                          errors.InvalidPolygonError, "fold back"),
    "polygon 1e200 m": (lambda: g.ObjectWrenchSpace.from_polygon([(0, 0), (1e200, 0), (0, 1e200)]),
                        errors.InvalidPolygonError, "unit"),
    "torque_scale 0": (lambda: g.inscribed_ball(OWS, box_grasp(), torque_scale=0), errors.InvalidInputError,
                       "positive length"),
    "torque_scale True": (lambda: g.inscribed_ball(OWS, box_grasp(), torque_scale=True), errors.InvalidTypeError,
                          "positive length"),
    "resistibility with a negligible finger": (
        lambda: g.resistibility(OWS, box_grasp() + [g.Contact([0, 0.03, 0], [0, 1, 0], 0.5, 1e-12)]),
        errors.InvalidForceError, "cannot resolve"),
    "edges in a scenario beyond 4096": (
        lambda: __import__("graspsim.scenario").scenario.parse_scenario(
            {"version": 1, "object": {"polygon": [[0, 0], [1, 0], [0, 1]]}, "measure": {"edges": 5000},
             "contacts": [{"point": [0.5, 0]}]}), errors.ScenarioError, "at most 4096"),
    "a TOML integer too large for a float": (
        lambda: __import__("graspsim.scenario").scenario.parse_scenario(
            {"version": 1, "object": {"polygon": [[0, 0], [1, 0], [0, 10**400]]}, "contacts": [{"point": [0.5, 0]}]}),
        errors.ScenarioError, "finite"),
    "shape parameters as a list": (lambda: __import__("graspsim.shapes").shapes.make_shape("rectangle", [1, 2]),
                                   errors.InvalidInputError, "mapping"),
    "a regular polygon of a billion sides": (
        lambda: __import__("graspsim.shapes").shapes.make_shape("regular_polygon", {"sides": 10**9}),
        errors.InvalidPolygonError, "100000"),
    "is_force_closure without contacts": (lambda: g.is_force_closure(OWS), errors.InvalidTypeError, "sequence"),
    "load_object scale '2'": (lambda: __import__("graspsim.objects").objects.load_object(BOX, scale="2"),
                              errors.InvalidInputError, "scale"),
    "load_object merge_tol 0": (lambda: __import__("graspsim.objects").objects.load_object(BOX, merge_tol=0),
                                errors.InvalidInputError, "merge_tol"),
}


@pytest.mark.parametrize("name", list(API_CASES))
def test_more_bad_inputs_are_clear_errors(name):
    call, exc, words = API_CASES[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", errors.GraspsimWarning)
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(exc, match=words) as info:
            call()
    assert isinstance(info.value, errors.GraspsimError)


def test_more_odd_but_valid_inputs_give_the_right_value():
    base = g.grasp_quality(OWS, box_grasp()).value
    cs = box_grasp()
    assert quiet(g.grasp_quality, OWS, [cs[0], cs[0]] + cs[1:]).value >= base  # a duplicate finger only helps
    assert quiet(g.grasp_quality, OWS, (c for c in cs)).value == base  # any iterable
    assert quiet(g.grasp_quality, OWS, cs, np.int64(8)).value == base
    assert g.Contact([0, 0, 0], [0, 0, 1], -0.0).friction == 0.0 and math.copysign(1, g.Contact(
        [0, 0, 0], [0, 0, 1], -0.0).friction) == 1
    assert np.allclose(g.Contact([0, 0, 0], [1e300, 1e300, 0]).normal, [2 ** -0.5, 2 ** -0.5, 0])
    from fractions import Fraction

    assert g.Contact([0, 0, 0], [0, 0, 1], 0.3, Fraction(1, 4)).max_force == 0.25
    # scaled objects: M is unchanged when object and contacts are scaled together (property 2)
    for k in (1e-6, 1e6):
        big = g.ObjectWrenchSpace.from_mesh(BOX.copy().apply_scale(k))
        q = quiet(g.grasp_quality, big, [c.replace(point=c.point * k) for c in cs])
        assert q.value == pytest.approx(base, rel=1e-9)
    # a triangle soup (vertices not shared) is merged and measured as the closed box
    soup = _mesh(BOX.triangles.reshape(-1, 3), np.arange(36).reshape(-1, 3))
    ows = quiet(g.ObjectWrenchSpace.from_mesh, soup)
    assert ows.closed and quiet(g.grasp_quality, ows, cs).value == pytest.approx(base, rel=1e-12)


# ------------------------------------------------------------------ more bad inputs (CLI)
POLY = 'polygon = [[0, 0], [0.04, 0], [0.04, 0.02], [0, 0.02]]'
TWO = '[[contacts]]\npoint = [0.01, 0.0]\n[[contacts]]\npoint = [0.03, 0.02]\n'
CLI_CASES = {
    "inward normal": (POLY, "", '[[contacts]]\npoint = [0.01, 0.0]\nnormal = [0, 1]\n'
                      '[[contacts]]\npoint = [0.03, 0.02]\n', "into the object"),
    "tangent normal": (POLY, "", '[[contacts]]\npoint = [0.01, 0.0]\nnormal = [1, 0]\n', "tangent"),
    "pentagram": ("polygon = " + str(STAR.tolist()), "", '[[contacts]]\npoint = [0.0, 0.05]\n', "not simple"),
    "boolean friction": (POLY, "friction = true", TWO, "friction"),
    "string max_force": (POLY, 'max_force = "1"', TWO, "max_force"),
    "infinite max_force": (POLY, "max_force = inf", TWO, "finite"),
    "edges 1e5": ('mesh = "ROOK"', "edges = 100000", "", "at most 4096"),
    "off the surface": (POLY, "", '[[contacts]]\npoint = [0.01, 0.5]\n', "off the object's surface"),
    "NaN origin": (POLY, "origin = [nan, 0]", TWO, "finite"),
    "polygon on a line": ("polygon = [[0, 0], [1, 0], [2, 0]]", "", TWO, "not simple"),
    "missing mesh": ('mesh = "nope.stl"', "", '[[contacts]]\npoint = [0, 0, 0]\n', "not found"),
    "empty mesh file": ('mesh = "empty.stl"', "", '[[contacts]]\npoint = [0, 0, 0]\n', "empty"),
    "mesh file without triangles": ('mesh = "junk.stl"', "", '[[contacts]]\npoint = [0, 0, 0]\n', "no triangles"),
    "unit mistake (mm)": ('mesh = "ROOK"\nscale = 1000', "", "", "off the object's surface"),
}


@pytest.mark.parametrize("name", list(CLI_CASES))
def test_cli_bad_grasp_files_exit_2_with_one_line(tmp_path, capsys, name):
    obj, measure, contacts, words = CLI_CASES[name]
    rook = ROOT / "assets" / "objects" / "rook_coarse.stl"
    obj = obj.replace('"ROOK"', f'"{rook}"')
    if "ROOK" in CLI_CASES[name][0] and not contacts:
        contacts = f"[[contacts]]\npoint = {ROOK_POINTS[0]}\n"
    (tmp_path / "empty.stl").write_bytes(b"")
    (tmp_path / "junk.stl").write_text("solid x\n garbage\nendsolid x\n")
    f = tmp_path / "bad.toml"
    f.write_text(f"version = 1\n[object]\n{obj}\n[measure]\n{measure}\n{contacts}")
    rc, out, err = run_cli(capsys, f)
    assert rc == 2, err
    assert len(err.strip().splitlines()) == 1 and "error" in err and words in err and "Traceback" not in err


def _simple_brute(xy):
    """Plain pairwise test (exact in rationals) for the seeded comparison below."""
    from fractions import Fraction as Q

    p = [(Q(float(x)), Q(float(y))) for x, y in xy]
    n = len(p)

    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    def on(a, b, c):
        return orient(a, b, c) == 0 and min(a[0], b[0]) <= c[0] <= max(a[0], b[0]) \
            and min(a[1], b[1]) <= c[1] <= max(a[1], b[1])

    def meet(a, b, c, d):
        d1, d2, d3, d4 = orient(c, d, a), orient(c, d, b), orient(a, b, c), orient(a, b, d)
        if ((d1 > 0 > d2) or (d1 < 0 < d2)) and ((d3 > 0 > d4) or (d3 < 0 < d4)):
            return True
        return on(c, d, a) or on(c, d, b) or on(a, b, c) or on(a, b, d)

    for i in range(n):
        for j in range(i + 1, n):
            a, b, c, d = p[i], p[(i + 1) % n], p[j], p[(j + 1) % n]
            if j == i + 1:
                if on(a, b, d) or on(c, d, a):
                    return False
            elif i == 0 and j == n - 1:
                if on(a, b, c) or on(c, d, b):
                    return False
            elif meet(a, b, c, d):
                return False
    return True


def test_the_simple_polygon_check_agrees_with_a_plain_pairwise_test():
    from graspsim.measure.ows import check_simple_polygon

    rng = np.random.default_rng(5)
    verdicts = []
    for k in range(300):
        n = int(rng.integers(3, 12))
        if k % 2:  # star-shaped (simple) polygons, sometimes with a vertex pushed across
            a = np.sort(rng.uniform(0, 2 * np.pi, n))
            xy = np.c_[np.cos(a), np.sin(a)] * rng.uniform(0.2, 1.0, (n, 1))
            if k % 3 == 0:
                xy[0] = -xy[n // 2] * 0.5
        else:  # random points in random order: mostly not simple
            xy = rng.integers(0, 5, (n, 2)).astype(float)
        if len(np.unique(xy, axis=0)) < n:
            continue
        want = _simple_brute(xy)
        try:
            check_simple_polygon(xy)
            got = True
        except errors.SelfIntersectingPolygonError:
            got = False
        assert got == want, xy.tolist()
        verdicts.append(want)
    assert 30 < sum(verdicts) < len(verdicts) - 30  # both kinds were tried


def test_load_object_keeps_a_cavity_inward():
    from graspsim.objects import load_object

    cavity = flip_faces(trimesh.creation.box((0.05, 0.03, 0.02)), np.arange(12))
    hollow = trimesh.Trimesh(np.vstack([BOX.vertices, cavity.vertices]), np.vstack([BOX.faces, cavity.faces + 8]),
                             process=False)
    shuffled = flip_faces(hollow, [0, 5, 13, 20])  # and a few faces wound the wrong way
    m = quiet(load_object, shuffled)
    assert m.volume == pytest.approx(0.1 * 0.06 * 0.04 - 0.05 * 0.03 * 0.02, rel=1e-12)


def test_contact_checks_say_what_the_plain_nearest_face_route_says(monkeypatch):
    # the contact checks find nearest faces by bounds where they can (ObjectWrenchSpace.nearest_faces);
    # on two built-in scans, for contacts inside faces, on edges and corners and off the surface, with
    # normals from exact to reversed, they raise and warn exactly what the closest-point route did
    from graspsim.measure.surface import check_contacts

    def outcome(ows, cs):
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            try:
                check_contacts(ows, cs)
                said = "ok"
            except errors.GraspsimError as exc:
                said = f"{type(exc).__name__}: {exc}"
        return said, [f"{type(w.message).__name__}: {w.message}" for w in seen]

    rng = np.random.default_rng(41)
    kinds = set()
    for name in ("rook", "lion"):
        ows = g.ObjectWrenchSpace.from_mesh(builtin_object(name))
        V, F = ows.vertices, ows.face_vertices
        for t in range(80):
            f = rng.integers(len(F), size=3)
            e = rng.random(3)
            bary = [rng.dirichlet([1, 1, 1], size=3), np.eye(3)[rng.integers(3, size=3)],
                    np.c_[e, 1.0 - e, np.zeros(3)]][t % 3]  # inside, at corners, on edges
            P = np.einsum("ij,ijk->ik", bary, V[F[f]])
            if t % 4 == 3:
                P += rng.normal(scale=ows.size * 1e-4 * [0.3, 3.0][t % 2], size=P.shape)
            N = ows.face_normals[f] + rng.normal(scale=[0.0, 0.5, 1.5][t % 3], size=(3, 3))
            cs = [g.Contact(p, n / np.linalg.norm(n), 0.5) for p, n in zip(P, N)]
            new = outcome(ows, cs)
            with monkeypatch.context() as m:
                m.setattr(g.ObjectWrenchSpace, "nearest_faces", g.ObjectWrenchSpace.closest_many)
                old = outcome(ows, cs)
            assert new == old, (name, t)
            kinds.add((new[0].split(":")[0], bool(new[1])))
    assert {("ok", False), ("ok", True), ("ContactOffSurfaceError", False)} <= kinds
    assert any(k[0] == "InwardNormalError" for k in kinds)
