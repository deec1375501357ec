"""Test and benchmark scenes shared by tests/ and bench/ (plain numpy)."""
import numpy as np

#: the six faces of a cube as corner indices of ``cube_corners`` (each split in two)
_FACES = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]


def cube_triangles(h=1.0):
    """The 12 triangles (12, 3, 3) of the cube [-h, h]^3: the paper's Table 1 room and
    the benches' and tests' closed rooms around a hole."""
    v = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-h, h)], float)
    tris = []
    for a, b, c, d in _FACES:
        tris += [(v[a], v[b], v[c]), (v[a], v[c], v[d])]
    return np.array(tris)
