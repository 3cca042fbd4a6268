"""Sizes this machine cannot hold raise a MemoryError naming the setting, before anything
large is allocated, and the interpreter keeps working. Without these checks
these calls would abort the interpreter or grow its memory without limit."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import rfx
from rfx.errors import MemoryLimitError, RfxError

linux_only = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="needs the machine's memory (MemTotal)"
)


def _still_works() -> None:
    model = rfx.models.Ensemble(members=2, hidden=[8], epochs=2)
    x = np.linspace(-1.0, 1.0, 16).reshape(-1, 1)
    model.fit(x, np.sin(x))
    assert model.predict(x).mean.shape == (16, 1)


def test_memory_limit_error_is_a_memory_error_and_an_rfx_error():
    assert issubclass(MemoryLimitError, MemoryError)
    assert issubclass(MemoryLimitError, RfxError)


@linux_only
def test_a_billion_episodes_raise_naming_episodes_and_steps():
    with pytest.raises(MemoryError) as info:
        rfx.explore(episodes=10**9, progress=False)
    assert isinstance(info.value, MemoryLimitError)
    message = str(info.value)
    assert "episodes × steps = 1000000000 × 200" in message
    assert "of memory; this machine has" in message
    _still_works()


@linux_only
def test_a_huge_hidden_layer_raises_when_the_ensemble_is_built():
    with pytest.raises(MemoryLimitError) as info:
        rfx.models.Ensemble(hidden=[10**12])
    assert "hidden = [1000000000000]" in str(info.value)
    _still_works()


@linux_only
def test_a_huge_member_count_raises_when_the_ensemble_is_built():
    with pytest.raises(MemoryLimitError) as info:
        rfx.models.Ensemble(members=10**12)
    assert "ensemble members × parameters per member" in str(info.value)
    assert "1000000000000 ×" in str(info.value)
    _still_works()


def test_widths_whose_size_overflows_raise_everywhere():
    with pytest.raises(MemoryLimitError, match="overflows"):
        rfx.models.Ensemble(hidden=[2**62, 2**62])
    _still_works()


@linux_only
def test_an_exact_gp_on_too_many_rows_raises_before_its_kernel_matrix():
    x = np.zeros((2**21, 1))
    with pytest.raises(MemoryLimitError, match=r"gp training rows² × outputs = 2097152 × 2097152"):
        rfx.models.GaussianProcess().fit(x, x)
    _still_works()


@linux_only
def test_a_huge_horizon_in_a_config_raises():
    with pytest.raises(MemoryLimitError, match="icem colored-noise tables"):
        rfx.explore(config={"mpc": {"icem": {"horizon": 10**8}}}, progress=False)
    _still_works()
