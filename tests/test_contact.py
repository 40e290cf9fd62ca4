import numpy as np
import pytest

import graspsim as g
from graspsim import errors


def test_normal_is_made_unit_and_frozen():
    c = g.Contact([0, 0, 0], [0, 0, 2.0], 0.3, 1.0)
    assert np.allclose(c.normal, [0, 0, 1])
    with pytest.raises(Exception):
        c.friction = 0.5
    with pytest.raises(ValueError):
        c.point[0] = 1.0  # read-only arrays


@pytest.mark.parametrize(
    "kwargs, exc, words",
    [
        (dict(point=[0, np.nan, 0]), errors.NonFiniteError, "non-finite"),
        (dict(normal=[0, 0, 0]), errors.InvalidNormalError, "zero"),
        (dict(normal=[0, 1]), errors.InvalidNormalError, "components"),
        (dict(friction=-0.1), errors.InvalidFrictionError, ">= 0"),
        (dict(max_force=0.0), errors.InvalidForceError, "> 0"),
        (dict(max_force=float("inf")), errors.NonFiniteError, "finite"),
        (dict(point=[0, 0, 0, 0]), errors.InvalidNormalError, "2 or 3"),
    ],
)
def test_bad_contacts_are_named(kwargs, exc, words):
    args = dict(point=[0, 0, 0], normal=[0, 0, 1], friction=0.3, max_force=1.0)
    args.update(kwargs)
    with pytest.raises(exc, match=words):
        g.Contact(**args)
    assert issubclass(exc, g.GraspsimError)


def test_equality_and_replace():
    a = g.Contact([0, 0], [0, 1], 0.3, 1.0)
    assert a == g.Contact([0, 0], [0, 1], 0.3, 1.0)
    b = a.replace(max_force=2.0)
    assert b.max_force == 2.0 and a.max_force == 1.0 and a != b
