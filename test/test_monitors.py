"""The nodes' input bookkeeping: the two halves of one sample paired by stamp."""
from coni_tracker.nodes.monitors import HalfPairs


def test_halves_pair_by_stamp_in_either_order():
    pairs = HalfPairs()
    assert pairs.add(10, 0, 'twist@10') is None
    assert pairs.add(20, 1, 'accel@20') is None
    assert pairs.add(10, 1, 'accel@10') == ('twist@10', 'accel@10')
    assert pairs.add(20, 0, 'twist@20') == ('twist@20', 'accel@20')
    assert pairs.unpaired == 0


def test_a_completed_pair_drops_the_older_halves_whose_partner_was_lost():
    pairs = HalfPairs()
    pairs.add(10, 0, 'a')                  # its accel never comes
    pairs.add(15, 1, 'b')                  # its twist never comes
    pairs.add(20, 0, 'c')
    assert pairs.add(20, 1, 'd') == ('c', 'd')
    assert pairs.unpaired == 2
    assert pairs.add(10, 1, 'late') is None     # the lost partner's half waits alone again


def test_incomplete_halves_are_capped():
    pairs = HalfPairs(keep=4)
    for k in range(10):
        assert pairs.add(k, 0, k) is None
    assert pairs.unpaired == 6                   # 0..5 dropped, 6..9 kept
    assert pairs.add(9, 1, 'x') == (9, 'x')
    assert pairs.unpaired == 9                   # and 6..8 with the completed pair
