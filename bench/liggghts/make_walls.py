"""Writes the six wall planes of the shared DEM benchmark as ASCII STL meshes for LIGGGHTS.

Each wall is a square of two triangles, larger than the box so that no grain meets an edge;
normals point into the box (LIGGGHTS does not need them, a reader of the files might).
"""
import os
import sys

HX, HY, HZ = 3.81e-3, 3.81e-3, 5.715e-3
E = 1.5  # how far the squares reach past the box, as a multiple of its half-widths


def square(axis, value, normal):
    # The two in-plane axes and their half-lengths.
    half = {0: HX * E, 1: HY * E, 2: HZ * E}
    a, b = [i for i in range(3) if i != axis]
    corners = []
    for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        p = [0.0, 0.0, 0.0]
        p[axis] = value
        p[a] = sa * half[a]
        p[b] = sb * half[b]
        corners.append(p)
    return [(corners[0], corners[1], corners[2]), (corners[0], corners[2], corners[3])], normal


def write(path, triangles, normal):
    with open(path, "w") as f:
        f.write("solid wall\n")
        for tri in triangles:
            f.write("  facet normal %g %g %g\n    outer loop\n" % tuple(normal))
            for v in tri:
                f.write("      vertex %.9e %.9e %.9e\n" % tuple(v))
            f.write("    endloop\n  endfacet\n")
        f.write("endsolid wall\n")


out = sys.argv[1]
os.makedirs(out, exist_ok=True)
for name, axis, value, normal in (
    ("xlo", 0, -HX, (1, 0, 0)), ("xhi", 0, HX, (-1, 0, 0)),
    ("ylo", 1, -HY, (0, 1, 0)), ("yhi", 1, HY, (0, -1, 0)),
    ("zlo", 2, -HZ, (0, 0, 1)), ("zhi", 2, HZ, (0, 0, -1)),
):
    tris, n = square(axis, value, normal)
    write(os.path.join(out, name + ".stl"), tris, n)
