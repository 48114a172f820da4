"""Exact geometry: rational conversion, predicates, convex polyhedra. Knows nothing of FE."""
