"""Built-in planar shapes: geometry, winding, the half C as the upper half of the C, parameter checks."""

import numpy as np
import pytest

from graspsim.errors import InvalidInputError, InvalidPolygonError
from graspsim.shapes import SHAPES, half_c, letter_c, make_shape, shape_parameters


def area(xy):
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_every_shape_is_counter_clockwise_with_positive_area(name):
    xy = make_shape(name)
    assert xy.ndim == 2 and xy.shape[1] == 2 and len(xy) >= 3
    assert area(xy) > 0


def test_letter_c_area_is_box_minus_opening():
    w, h, t = 0.06, 0.08, 0.02
    assert area(letter_c(w, h, t)) == pytest.approx(w * h - (w - t) * (h - 2 * t))


def test_half_c_is_the_upper_half_of_the_c():
    w, h, t = 0.05, 0.09, 0.015
    c, hc = letter_c(w, h, t), half_c(w, h, t)
    assert area(hc) == pytest.approx(area(c) / 2)
    assert hc[:, 1].min() == pytest.approx(h / 2)
    # every vertex of the half C above the cut is a vertex of the C
    for p in hc[hc[:, 1] > h / 2 + 1e-12]:
        assert np.min(np.linalg.norm(c - p, axis=1)) < 1e-12


def test_shape_scales_linearly():
    assert np.allclose(letter_c(0.12, 0.16, 0.04), 2 * letter_c(0.06, 0.08, 0.02))


def test_regular_polygon_vertices_on_circle():
    xy = make_shape("regular_polygon", {"sides": 7, "radius": 0.03})
    assert len(xy) == 7 and np.allclose(np.linalg.norm(xy, axis=1), 0.03)


@pytest.mark.parametrize("params", [{"thickness": 0.05}, {"thickness": 0.07}, {"width": -1.0}, {"height": 0.0}])
def test_bad_c_dimensions_are_rejected(params):
    with pytest.raises(InvalidPolygonError):
        make_shape("letter_c", params)


def test_unknown_shape_and_parameter_list_the_accepted_ones():
    with pytest.raises(InvalidInputError, match="letter_c"):
        make_shape("letter_q")
    with pytest.raises(InvalidInputError, match="accepted: width, height, thickness"):
        make_shape("half_c", {"radius": 1.0})
    assert set(shape_parameters("letter_c")) == {"width", "height", "thickness"}
