"""The lane layout states itself: the blocks are disjoint, cover the state, and are in the docstring's order."""

import re

import numpy as np
import pytest

from biflag.model import lanes


def _docstring_rows() -> list[tuple[str, int]]:
    """(name, rows) of each entry of the module docstring's table, in its order.

    `NAME` is one row, `NAME + 0..k` k + 1 rows, and `NAME, NAME + 1, ...` (the nodes) as many as the networks need (0).
    """
    table = lanes.__doc__.split("as many rows as it declares:\n\n", 1)[1].split("\n\n", 1)[0]
    entries = []
    for line in table.splitlines():
        left = re.match(r"    (\S.*?)\s{2,}\S", line).group(1)
        if left.endswith(", ..."):
            entries.append((left.split(",")[0], 0))
            continue
        for item in left.split(", "):
            name, _, span = item.partition(" + 0..")
            entries.append((name, int(span) + 1 if span else 1))
    return entries


def test_the_docstring_lists_every_row_in_the_order_of_the_blocks():
    rows, documented = 0, []
    for name, size in _docstring_rows():
        assert getattr(lanes, name) == rows, f"the docstring puts {name} at row {rows}, lanes at {getattr(lanes, name)}"
        documented.append(name)
        rows += size
    assert rows == lanes.NODES and documented[-1] == "NODES"
    firsts = [name for name, _ in lanes.BLOCKS]
    assert [name for name in documented if name in lanes.FIRST_ROW] == firsts  # the blocks in the docstring's order
    assert set(firsts) <= set(documented)


def test_the_blocks_are_disjoint_and_cover_the_state():
    owner = np.full(lanes.NODES, -1)
    for b, (name, size) in enumerate(lanes.BLOCKS):
        first = lanes.FIRST_ROW[name]
        assert size >= 0 and (owner[first : first + size] == -1).all(), f"block {name} overlaps another"
        owner[first : first + size] = b
    assert (owner >= 0).all(), f"rows {np.flatnonzero(owner < 0)} belong to no block"
    assert lanes.BLOCKS[-1] == ("NODES", 0) and lanes.NODES == sum(size for _, size in lanes.BLOCKS)


def test_every_named_row_is_its_own_and_in_the_state():
    named = {k: v for k, v in vars(lanes).items()
             if k.isupper() and not k.startswith("_") and isinstance(v, int) and k != "INPUT_SLOTS"}  # a count
    assert len(set(named.values())) == len(named), "two row names share a row"
    assert all(0 <= row < lanes.NODES for name, row in named.items() if name != "NODES")


def test_network_slots_are_the_arm_lengths_the_sensed_rows_then_the_nodes():
    assert [lanes.slot_row(s) for s in range(7)] == [lanes.L12, lanes.L13, lanes.L23, lanes.SENSED, lanes.SENSED + 1,
                                                      lanes.NODES, lanes.NODES + 1]


@pytest.mark.parametrize("n_nodes", [0, 7])
def test_a_new_state_has_the_blocks_and_the_nodes(n_nodes, rng):
    pos = rng.normal(size=(4, 3, 2))
    light = rng.normal(size=(4, 2))
    members = np.array([2, 0])
    S = lanes.new_state(pos, light, members, n_nodes)
    assert S.shape == (lanes.NODES + n_nodes, 2)
    out = np.zeros((2, 3, 2))
    for l in range(2):
        lanes.store_positions(S, l, out, l)
    np.testing.assert_array_equal(out, pos[members])
    np.testing.assert_array_equal(S[[lanes.LIGHT_X, lanes.LIGHT_Y]].T, light[members])
    assert (S[lanes.FAILED] == -1).all() and (S[lanes.X1_BEFORE] == S[lanes.X1]).all()
