"""Generator of graspsim's built-in objects (see ``assets/make_objects.py``).

Implicit models (:mod:`.models`) are meshed by marching cubes (:mod:`.mesher`)
and decimated to a face budget by quadric edge collapse (:mod:`.qem`); the
result is written as binary STL (:mod:`.stl`). Pure numpy + scikit-image, and
deterministic: the same files bit for bit on every run.
"""

from .build import BUDGETS, RESOLUTIONS, build_object
from .models import MODELS
from .stl import stl_bytes

__all__ = ["BUDGETS", "MODELS", "RESOLUTIONS", "build_object", "stl_bytes"]
