//! 3-D Delaunay tetrahedralization (placeholder until the implementation lands).
