"""BSH cases shared by several test files (``tests/`` is on ``sys.path``, see conftest)."""

from csgsynth.bsh.format import Bsh, Sample
from csgsynth.csg.surfaces import Plane

ISLAND_BOX = [[-0.5, -0.5, 0], [3.5, 1.5, 0]]


def island_bsh() -> Bsh:
    """Two unit squares side by side (x in [0, 1] and [2, 3], y in [0, 1]) sharing their
    top and bottom lines; only the left square's top and bottom carry samples, so the
    plain graph cut keeps both and the right square's top and bottom are islands."""
    planes = [
        Plane((-1, 0, 0), 0), Plane((1, 0, 0), 1), Plane((-1, 0, 0), -2), Plane((1, 0, 0), 3),
        Plane((0, -1, 0), 0), Plane((0, 1, 0), 1),
    ]
    samples = [
        Sample((0, 0.5, 0), 0, 1), Sample((1, 0.5, 0), 1, 1), Sample((2, 0.5, 0), 2, 1),
        Sample((3, 0.5, 0), 3, 1), Sample((0.5, 0, 0), 4, 1), Sample((0.5, 1, 0), 5, 1),
    ]
    return Bsh(planes, samples, bbox=ISLAND_BOX, resolution=64, dims=2)
