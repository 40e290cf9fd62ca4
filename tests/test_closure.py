import numpy as np
import pytest

import graspsim as g


@pytest.mark.parametrize(
    "contacts, expected",
    [
        # 2D antipodal pair with friction: force closure
        ([g.Contact([0, 0], [0, -1], 0.3), g.Contact([0, 0.02], [0, 1], 0.3)], True),
        # the same without friction: not
        ([g.Contact([0, 0], [0, -1], 0.0), g.Contact([0, 0.02], [0, 1], 0.0)], False),
        # 3D: two point contacts never (nothing resists a turn about their line)
        ([g.Contact([-0.05, 0, 0], [-1, 0, 0], 0.9), g.Contact([0.05, 0, 0], [1, 0, 0], 0.9)], False),
        # 3D: one against two on opposite faces of a cube
        ([g.Contact([-0.05, 0, 0], [-1, 0, 0], 0.5), g.Contact([0.05, -0.02, 0], [1, 0, 0], 0.5),
          g.Contact([0.05, 0.02, 0], [1, 0, 0], 0.5)], True),
        # 3D: all pushing the same way
        ([g.Contact([x, 0, 0.05], [0, 0, 1], 0.5) for x in (-0.03, 0, 0.03)], False),
    ],
)
def test_textbook_cases(contacts, expected):
    origin = np.zeros(contacts[0].dim)
    assert g.is_force_closure(contacts, origin) is expected


def test_independent_of_origin_and_max_forces():
    cs = [g.Contact([-0.05, 0, 0], [-1, 0, 0], 0.5), g.Contact([0.05, -0.02, 0], [1, 0, 0], 0.5),
          g.Contact([0.05, 0.02, 0], [1, 0, 0], 0.5)]
    for o in ([0, 0, 0], [1, 2, 3]):
        assert g.is_force_closure(cs, o)
        assert g.is_force_closure([c.replace(max_force=7.0) for c in cs], o)
