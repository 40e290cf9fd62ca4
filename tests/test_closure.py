import numpy as np
import pytest
import trimesh

import graspsim as g
from graspsim import errors

BAR = g.ObjectWrenchSpace.from_polygon([(-0.01, 0), (0.01, 0), (0.01, 0.02), (-0.01, 0.02)])
CUBE = g.ObjectWrenchSpace.from_mesh(trimesh.creation.box((0.1, 0.1, 0.1)))


@pytest.mark.parametrize(
    "ows, contacts, expected",
    [
        # 2D antipodal pair with friction: force closure
        (BAR, [g.Contact([0, 0], [0, -1], 0.3), g.Contact([0, 0.02], [0, 1], 0.3)], True),
        # the same without friction: not
        (BAR, [g.Contact([0, 0], [0, -1], 0.0), g.Contact([0, 0.02], [0, 1], 0.0)], False),
        # 3D: two point contacts never (nothing resists a turn about their line)
        (CUBE, [g.Contact([-0.05, 0, 0], [-1, 0, 0], 0.9), g.Contact([0.05, 0, 0], [1, 0, 0], 0.9)], False),
        # 3D: one against two on opposite faces of a cube
        (CUBE, [g.Contact([-0.05, 0, 0], [-1, 0, 0], 0.5), g.Contact([0.05, -0.02, 0], [1, 0, 0], 0.5),
                g.Contact([0.05, 0.02, 0], [1, 0, 0], 0.5)], True),
        # 3D: all pushing the same way
        (CUBE, [g.Contact([x, 0, 0.05], [0, 0, 1], 0.5) for x in (-0.03, 0, 0.03)], False),
    ],
)
def test_textbook_cases(ows, contacts, expected):
    assert g.is_force_closure(ows, contacts) is expected


def test_independent_of_origin_and_max_forces():
    cs = [g.Contact([-0.05, 0, 0], [-1, 0, 0], 0.5), g.Contact([0.05, -0.02, 0], [1, 0, 0], 0.5),
          g.Contact([0.05, 0.02, 0], [1, 0, 0], 0.5)]
    for o in ([0, 0, 0], [1, 2, 3]):
        ows = CUBE.with_origin(o)
        assert g.is_force_closure(ows, cs)
        assert g.is_force_closure(ows, [c.replace(max_force=7.0) for c in cs])
        assert g.is_force_closure(ows, [c.replace(max_force=1e-15) for c in cs])


def test_old_call_form_still_works_with_a_deprecation_warning():
    cs = [g.Contact([0, 0], [0, -1], 0.3), g.Contact([0, 0.02], [0, 1], 0.3)]
    with pytest.warns(errors.GraspsimDeprecationWarning, match=r"is_force_closure\(ows, contacts"):
        assert g.is_force_closure(cs, np.zeros(2)) is g.is_force_closure(BAR.with_origin([0, 0]), cs)
    with pytest.warns(DeprecationWarning):
        with pytest.raises(errors.NonFiniteError, match="origin"):
            g.is_force_closure(cs, [np.nan, 0])
