"""The kernels' draws (swarmsim.kernels.pcg over swarmsim.rng.state_words) are numpy's, bit for bit."""

from __future__ import annotations

import copy
import pickle

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmsim import jit
from swarmsim.kernels import pcg
from swarmsim.rng import Streams, state_words, stream

jit.load()


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**63), counts=st.lists(st.tuples(st.booleans(), st.integers(0, 300)), max_size=8))
def test_kernel_draws_interleaved_with_python_draws_are_one_numpy_stream(seed, counts):
    generator = np.random.Generator(np.random.PCG64(seed))
    twin = copy.deepcopy(generator)
    words = state_words(generator)
    assert words is not None
    got = [pcg.random(words, n) if in_kernel else generator.random(n) for in_kernel, n in counts]
    want = twin.random(sum(n for _, n in counts))
    assert np.array_equal(np.concatenate([np.empty(0), *got]), want)
    assert generator.bit_generator.state == twin.bit_generator.state  # the generator's own state moved
    assert np.array_equal(generator.random(5), twin.random(5))


def test_words_are_the_state_and_increment_halves():
    generator = stream(np.random.SeedSequence(4), "radio")
    state = generator.bit_generator.state["state"]
    words = [int(w) for w in state_words(generator)]
    assert words[0] + (words[1] << 64) == state["state"]
    assert words[2] + (words[3] << 64) == state["inc"]


def test_setting_the_state_in_python_moves_the_words_too():
    generator, other = np.random.default_rng(1), np.random.default_rng(2)
    words = state_words(generator)
    generator.bit_generator.state = other.bit_generator.state
    assert np.array_equal(pcg.random(words, 10), other.random(10))


def test_other_bit_generators_are_not_aliased():
    for bits in (np.random.PCG64DXSM(1), np.random.MT19937(1), np.random.Philox(1), np.random.SFC64(1)):
        assert state_words(np.random.Generator(bits)) is None
    assert state_words(np.random.RandomState(1)) is None
    assert state_words(object()) is None


def test_the_words_keep_their_generator_alive():
    words = state_words(np.random.Generator(np.random.PCG64(7)))
    np.random.Generator(np.random.PCG64(8)).random(100)  # memory that a freed generator could reuse
    assert np.array_equal(pcg.random(words, 3), np.random.Generator(np.random.PCG64(7)).random(3))


def test_streams_copied_or_pickled_draw_from_their_own_generators():
    streams = Streams(3)
    pcg.random(streams.words("store"), 5)
    for twin in (copy.deepcopy(streams), pickle.loads(pickle.dumps(streams))):
        assert twin.words("store") is not streams.words("store")
        assert np.array_equal(pcg.random(twin.words("store"), 4), copy.deepcopy(streams.store).random(4))
        assert twin.store.bit_generator.state != streams.store.bit_generator.state  # twin advanced, not ours
        assert np.array_equal(twin.store.random(3), copy.deepcopy(streams.store).random(7)[4:])


def test_streams_words_are_cached_and_the_generators_own():
    streams = Streams(5)
    assert streams.words("planner") is streams.words("planner")
    twin = copy.deepcopy(streams.planner)
    pcg.random(streams.words("planner"), 9)
    twin.random(9)
    assert streams.planner.bit_generator.state == twin.bit_generator.state
