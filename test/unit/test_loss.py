"""Loss counting from publication sequence numbers and stamps (sensorless_speed.loss)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sensorless_speed.loss import LossBook, LossCounter


@settings(max_examples=200, deadline=None)
@given(st.lists(st.booleans(), min_size=2, max_size=400), st.integers(1, 10_000))
def test_sequence_gaps_count_exactly_the_messages_never_observed(kept, first):
    """Numbers first..first+n-1 published, a random subset observed in order: lost =
    the unobserved ones between the first and the last observed."""
    seqs = [first + k for k, keep in enumerate(kept) if keep]
    c = LossCounter()
    for s in seqs:
        c.observe(s)
    if len(seqs) >= 2:
        assert c.lost == (seqs[-1] - seqs[0] + 1) - len(seqs)
    else:
        assert c.lost == 0
    assert c.received == len(seqs)


def test_unnumbered_messages_close_places_of_the_next_gap():
    """The events executor hands one message per wake-up without its number."""
    c = LossCounter()
    c.observe(1)
    c.observe(None)  # 2, taken without its number
    c.observe(3)
    assert c.lost == 0
    c.observe(None)  # 4
    c.observe(7)  # 5 and 6 lost
    assert c.lost == 2


def test_a_sequence_that_goes_back_is_a_new_publisher_not_a_loss():
    c = LossCounter()
    for s in (1, 2, 3, 1, 2, 5):
        c.observe(s)
    assert c.restarts == 1 and c.lost == 2  # 3 and 4 of the new publisher


def test_stamp_gaps_without_numbers():
    """1 kHz stamps with jitter below half a period; dropped indices are counted."""
    rng = np.random.default_rng(3)
    k = np.arange(2000)
    drop = rng.random(k.shape[0]) < 0.05
    drop[:20] = False  # the period is learnt on the first messages
    ns = k * 1_000_000 + rng.integers(-200_000, 200_000, k.shape[0])
    c = LossCounter()
    for stamp in ns[~drop]:
        c.observe(None, int(stamp))
    last = int(np.flatnonzero(~drop)[-1])
    assert c.lost == int(drop[: last + 1].sum())


def test_the_book_sums_losses_on_the_way_and_in_the_node():
    b = LossBook()
    for s in (1, 2, 5):
        b.counter("a").observe(s)
    b.counter("b").observe(1)
    b.drop("b", 3)
    assert b.lost("a") == 2 and b.lost("b") == 3 and b.total == 5
    assert b.by_topic() == {"a": 2, "b": 3}


@pytest.mark.parametrize("seq", [0, -1])
def test_no_number_is_not_a_number(seq):
    c = LossCounter()
    c.observe(seq)
    c.observe(seq)
    assert c.lost == 0 and c.received == 2
