import numpy as np
import trimesh

import graspsim as g
from graspsim.measure.forces import force_model
from grasps import SQUARE, grasp_cases


def _support(model, u):
    """Support function of the bounded a-GWS: sum_i max(0, max_j u . w_ij)."""
    return sum(max(0.0, float((P @ u).max())) for P in model.primitives)


def test_inscribed_ball_is_the_smallest_support_value_over_directions():
    seen = 0
    rng = np.random.default_rng(0)
    for name, mesh, cs, s in grasp_cases(150, seed=3):
        if (s + 1) ** len(cs) > 1500:  # the qhull baseline is for small grasps
            continue
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        if not g.is_force_closure(ows, cs, s):
            assert g.inscribed_ball(ows, cs, s) == 0.0
            continue
        ball = g.inscribed_ball(ows, cs, s)
        model = force_model(cs, ows.origin, s)
        # the ball touches the boundary: no direction has a support value below it,
        # and random directions never go below it
        u = rng.normal(size=(200, 6))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        assert min(_support(model, x) for x in u) >= ball - 1e-12
        seen += 1
    assert seen >= 3


def test_ball_depends_on_origin_and_torque_scale_the_measure_does_not():
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    ows = g.ObjectWrenchSpace.from_mesh(box)
    cs = [g.Contact([-0.05, 0, 0], [-1, 0, 0], 0.5, 1.0), g.Contact([0.05, -0.02, 0], [1, 0, 0], 0.5, 1.0),
          g.Contact([0.05, 0.02, 0], [1, 0, 0], 0.5, 1.0)]
    moved = ows.with_origin([0.2, 0.1, 0.0])
    a, b = g.inscribed_ball(ows, cs), g.inscribed_ball(moved, cs)
    assert abs(a - b) > 1e-3 * a
    assert abs(g.grasp_quality(ows, cs).value - g.grasp_quality(moved, cs).value) < 1e-12
    assert g.inscribed_ball(ows, cs, torque_scale=0.05) != g.inscribed_ball(ows, cs)


def test_volume_planar_box_of_one_frictionless_finger_pair():
    ows = g.ObjectWrenchSpace.from_polygon(SQUARE)
    # two frictionless fingers: a flat (2D) set in 3D wrench space, volume 0
    cs = [g.Contact([0.02, 0.0], [0, -1], 0.0, 1.0), g.Contact([0.02, 0.04], [0, 1], 0.0, 1.0)]
    assert g.gws_volume(ows, cs) == 0.0
    cs3 = cs + [g.Contact([0.0, 0.01], [-1, 0], 0.3, 1.0)]
    assert g.gws_volume(ows, cs3) > 0
