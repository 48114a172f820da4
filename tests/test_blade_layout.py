"""The O(changed) derivation of a cut mesh gives what the plain computations give.

A derived mesh keeps its per-copy arrays as a shared base plus the tetrahedra changed since
(:class:`cutfem.cutting.copies.CopyLayout`), regroups the node slots around the changed
tetrahedra only (:meth:`cutfem.cutting.nodes.NodeCollapse.regroup`) and assembles its arrays on
first use. Here every array is compared with one computed from scratch from the cut states (the
copies from the states' material cells, the nodes by a union-find over every glued slot, the
origins by a scatter over every slot), with a new base at every step, at none and at the
default, and on meshes that were derived from long before their arrays were asked for.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import nodes_from_scratch, octahedron, origins_from_scratch, square

import cutfem
import cutfem.cutting.copies as copies
from cutfem.cutting.affine import integer_affine_map
from cutfem.cutting.copies import CopyCounts
from cutfem.cutting.distribution import world_to_rest
from cutfem.errors import CutError
from cutfem.geometry.exact import homogeneous_from_floats


def _blade(k: int, y: float = 0.52):
    x0 = 0.1 + 0.07 * k
    pts = np.array([[x0, y, 0.3], [x0 + 0.07, y, 0.3], [x0 + 0.07, y, 0.7], [x0, y, 0.7]])
    return pts, np.array([[0, 1, 2], [0, 2, 3]])


def _plain_copies(emb):
    """element_parent, copy_cell, material_volume and copy offsets from the states alone."""
    top = emb.topology
    parent, cell, volume, counts = [], [], [], []
    for t in range(len(top.T)):
        st = emb.states.get(t)
        mc = [0] if st is None else st.material_cells()
        counts.append(len(mc))
        parent += [t] * len(mc)
        cell += mc
        volume += ([float(top.volume[t])] if st is None
                   else [max(st.volume_floats[c], 5e-324) for c in mc])
    return (np.array(parent), np.array(cell), np.array(volume),
            np.r_[0, np.cumsum(counts)])


def _check(emb, where):
    parent, cell, volume, offset = _plain_copies(emb)
    assert np.array_equal(emb.element_parent, parent), where
    assert np.array_equal(emb.copy_cell, cell), where
    assert np.array_equal(emb.material_volume, volume), where
    assert np.array_equal(emb.copy_offset, offset), where
    assert emb.n_elements == len(parent), where
    assert np.array_equal(emb.cut_mask(), np.isin(np.arange(len(offset) - 1),
                                                  list(emb.states))), where
    nodes, node_parent = nodes_from_scratch(emb)
    assert np.array_equal(emb.copy_nodes, nodes), where
    assert np.array_equal(emb.node_parent, node_parent), where
    assert emb.n_nodes == len(node_parent), where
    assert np.array_equal(emb.mesh.t, nodes.T) and np.array_equal(
        emb.mesh.p, emb.topology.X[node_parent].T), where


def _sequence():
    """(name, mesh, the mesh it was cut from): blade steps, a cut at deformed positions, a carve
    and cuts of the carved mesh, none of their arrays asked for before the next cut."""
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (5, 5, 5), "6tet", perturb=0.1, seed=3))
    out = []
    for k in range(5):
        nxt = emb.cut(_blade(k))
        out.append((f"blade {k}", nxt, emb))
        emb = nxt
    nxt = emb.cut(square(0, 0.61), positions=emb.topology.X[emb.node_parent] + [0, 0.01, 0])
    out.append(("deformed", nxt, emb))
    carved = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (3, 3, 3), "bcc")).carve(
        octahedron([0.51, 0.49, 0.5], 0.4))
    cut = carved.cut(square(2, 0.5))
    out += [("carved, cut", cut, carved), ("carved, cut twice", cut.cut(square(0, 0.45)), cut)]
    return out


@pytest.mark.parametrize("rebase", ["every step", "never", "default"])
def test_derived_meshes_equal_the_plain_computation(rebase, monkeypatch):
    if rebase == "every step":
        monkeypatch.setattr(copies, "REBASE_MIN", 0)
        monkeypatch.setattr(copies, "REBASE_FRACTION", 0.0)
    elif rebase == "never":
        monkeypatch.setattr(copies, "REBASE_MIN", 10 ** 9)
    seq = _sequence()
    for name, new, old in reversed(seq):            # the latest first: nothing assembled yet
        _check(new, name)
        origin, nodes = origins_from_scratch(old, new)
        assert np.array_equal(new.copy_origin, origin), name
        assert np.array_equal(new.node_origin, nodes), name


def test_a_new_base_happens_and_gives_the_same_meshes(monkeypatch):
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (5, 5, 5), "6tet", perturb=0.1, seed=3))
    monkeypatch.setattr(copies, "REBASE_MIN", 40)
    bases = set()
    for k in range(5):
        emb = emb.cut(_blade(k))
        bases.add(id(emb._layout.base[0]))
    assert len(bases) > 1                          # the overlay outgrew REBASE_MIN
    scratch = type(emb).from_states(emb.topology, emb.states)
    for attr in ("element_parent", "copy_cell", "material_volume", "copy_nodes", "node_parent"):
        assert np.array_equal(getattr(emb, attr), getattr(scratch, attr)), attr


def test_an_older_mesh_answers_the_same_after_later_cuts():
    """Meshes share their bases: cutting a mesh (twice, on two branches) must not change what
    the older mesh answers, whether it was asked before the later cuts or after."""
    emb0 = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (4, 4, 4), "6tet", perturb=0.1,
                                               seed=5))
    emb1 = emb0.cut(_blade(0))
    asked = {a: getattr(emb1, a).copy() for a in ("copy_nodes", "material_volume", "copy_cell")}
    emb2 = emb1.cut(_blade(1))
    branch = emb1.cut(_blade(1, y=0.37))
    emb2.cut(_blade(2)).cut(_blade(3))
    for a, v in asked.items():
        assert np.array_equal(getattr(emb1, a), v), a
    for name, emb in (("second", emb2), ("branch", branch), ("first", emb1), ("uncut", emb0)):
        _check(emb, name)
    origin, nodes = origins_from_scratch(emb1, branch)
    assert np.array_equal(branch.copy_origin, origin)
    assert np.array_equal(branch.node_origin, nodes)


def test_counts_and_offsets_of_a_few_tetrahedra_equal_the_full_arrays():
    rng = np.random.default_rng(7)
    m = 300
    base = rng.integers(0, 4, m)
    cut = rng.random(m) < 0.2
    for n_changed in (0, 1, 17, 120):
        tets = np.sort(rng.choice(m, n_changed, replace=False))
        c = CopyCounts(base, np.r_[0, np.cumsum(base)], cut, tets, rng.integers(0, 5, n_changed))
        every = np.arange(m)
        counts, offset, is_cut = c.counts(), c.offset(), c.is_cut()
        assert np.array_equal(c.counts_of(every), counts)
        assert np.array_equal(c.offsets_of(np.arange(m + 1)), offset)
        assert np.array_equal(offset, np.r_[0, np.cumsum(counts)])
        assert np.array_equal(c.is_cut_of(every), is_cut)
        assert np.array_equal(is_cut, cut | np.isin(every, tets))
        assert c.n == offset[-1]
        pick = rng.integers(0, m, 40)
        assert np.array_equal(c.offsets_of(pick), offset[pick])


def test_integer_affine_map_equals_the_map_in_fractions():
    """The deformed cut's world-to-rest map in integers gives the tuples of the map in
    fractions (its homogeneous-input path), and sends the current corners to the rest ones."""
    rng = np.random.default_rng(11)
    for trial in range(40):
        scale = 10.0 ** int(rng.integers(-5, 6))
        X = rng.normal(size=(4, 3)) * scale
        if np.linalg.det(X[1:] - X[0]) < 0:
            X = X[[0, 2, 1, 3]]
        emb = cutfem.EmbeddedMesh((X, np.array([[0, 1, 2, 3]])))
        rest = emb.topology.X[emb.topology.T[0]]
        cur = rest + rng.normal(size=(4, 3)) * scale * (0.2 if trial % 2 else 1.5)
        fast = integer_affine_map(rest.tolist(), cur.tolist())
        slow = world_to_rest(emb, 0, cur, homogeneous=True)
        for i in range(4):
            assert fast(cur[i].tolist()) == homogeneous_from_floats(rest[i])
        for p in rng.normal(size=(6, 3)) * scale:
            assert fast(p.tolist()) == slow(homogeneous_from_floats(p))
        assert world_to_rest(emb, 0, cur)(cur[1]) == homogeneous_from_floats(rest[1])
    flat = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])
    assert integer_affine_map(rest.tolist(), flat.tolist()) is None
    with pytest.raises(CutError, match="flat"):
        world_to_rest(emb, 0, flat)


@pytest.mark.parametrize("rebase_min", [0, 10 ** 9])
def test_updated_counts_equal_the_counts_replaced_in_a_full_array(rebase_min, monkeypatch):
    monkeypatch.setattr(copies, "REBASE_MIN", rebase_min)
    monkeypatch.setattr(copies, "REBASE_FRACTION", 0.0)
    rng = np.random.default_rng(3)
    m = 200
    full = rng.integers(0, 4, m)
    c = CopyCounts.of(full.copy())
    for _ in range(6):
        tets = np.sort(rng.choice(m, int(rng.integers(1, 30)), replace=False))
        new = rng.integers(0, 5, len(tets))
        c = c.updated(tets, new)
        full[tets] = new
        assert np.array_equal(c.counts(), full)
        assert np.array_equal(c.offsets_of(np.arange(m + 1)), np.r_[0, np.cumsum(full)])
        assert c.n == full.sum()
