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
