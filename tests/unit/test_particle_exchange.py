"""Contact partners by identity (the form in which they migrate between ranks): sphere
partners become ids and come back as positions in any set of distinct spheres; walls and
empty slots stay as they are; a partner beyond the set becomes an empty slot."""

from __future__ import annotations

import numpy as np
import pytest

from saltation_cli.parallel.particle_exchange import partners_to_ids, partners_to_indices
from saltation_cli.state import ParticleState


def _spheres() -> ParticleState:
    s = ParticleState.from_arrays(np.zeros((4, 3)), 0.01, 2650.0)
    s.ids[...] = [40, 10, 30, 20]
    s.contact_partner[:, :3] = [[1, -2, -1], [0, 3, -3], [-1, -1, -1], [2, 1, 0]]
    return s


def test_partners_go_to_ids_and_back_in_another_order():
    s = _spheres()
    by_id = partners_to_ids(s)
    assert by_id[:, :3].tolist() == [[10, -2, -1], [40, 20, -3], [-1, -1, -1], [30, 10, 40]]
    order = np.array([3, 1, 0, 2])  # the same spheres, rearranged (as after a migration)
    back = partners_to_indices(by_id[order], s.ids[order])
    assert s.ids[order][back[back >= 0]].tolist() == by_id[order][by_id[order] >= 0].tolist()
    assert np.array_equal(back < 0, by_id[order] < 0)


def test_a_partner_outside_the_set_becomes_an_empty_slot():
    by_id = partners_to_ids(_spheres())
    back = partners_to_indices(by_id, np.array([40, 10]))  # 20 and 30 are elsewhere now
    assert back[3, :3].tolist() == [-1, 1, 0] and back[0, :3].tolist() == [1, -2, -1]
    assert np.all(partners_to_indices(by_id, np.zeros(0, np.int64))[by_id >= 0] == -1)


def test_repeated_ids_are_refused():
    with pytest.raises(ValueError, match="distinct"):
        partners_to_indices(partners_to_ids(_spheres()), np.array([1, 1, 2]))


def test_neighbour_ranks_are_the_blocks_around():
    """The 3 x 3 blocks around a rank's, across the box on a periodic axis, each once."""
    from saltation_cli.parallel.decomposition import Decomposition
    from saltation_cli.parallel.particle_exchange import neighbour_ranks

    d = Decomposition((60, 10, 50), 5, 4)  # rank = ix * 4 + iz
    assert neighbour_ranks(d, 0, (True, False, True)) == sorted(
        {ix * 4 + iz for ix in (4, 0, 1) for iz in (3, 0, 1)}
    )
    assert neighbour_ranks(d, 0, (False, False, False)) == [0, 1, 4, 5]
    assert neighbour_ranks(Decomposition((60, 10, 50), 2, 1), 1, (True, False, True)) == [0, 1]


class _OneRank:
    """Just what ParticleExchange asks of a communicator before any message."""

    def __init__(self, rank):
        self.rank = rank

    def Get_rank(self):
        return self.rank

    def Create_dist_graph_adjacent(self, sources, destinations, reorder=False):
        return None

    def allgather(self, value):
        return [value]


def test_a_reach_beyond_the_neighbour_blocks_is_refused():
    """The spheres' messages go to the neighbour blocks only: a reach of a block width
    or more is an error naming the axis; on a row of three periodic blocks any reach is
    fine (every block is a neighbour)."""
    from saltation_cli.parallel.decomposition import Decomposition
    from saltation_cli.parallel.particle_exchange import ParticleExchange

    lengths, periodic = (0.06, 0.01, 0.04), (True, False, True)
    ex = ParticleExchange(Decomposition((60, 10, 40), 6, 1), lengths, periodic, _OneRank(2))
    ex._check_reach(np.array([0.5e-3, 9.9e-3]))  # blocks of 10 mm along x
    with pytest.raises(ValueError, match="along x"):
        ex._check_reach(np.array([10.0e-3]))
    row = ParticleExchange(Decomposition((60, 10, 40), 3, 1), lengths, periodic, _OneRank(1))
    row._check_reach(np.array([30.0e-3]))
