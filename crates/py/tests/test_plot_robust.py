"""``rfx.plot`` on the committed ``rfx robust`` results: each experiment's figure is written,
and files of the wrong kind are refused with a message naming them."""

from pathlib import Path

import pytest

import rfx.plot

RESULTS = Path(__file__).resolve().parents[3] / "results" / "robust"


def test_robust_figures_are_written(tmp_path):
    pytest.importorskip("matplotlib")
    files = sorted(map(str, RESULTS.glob("*.json")))
    assert len(files) == 8
    assert rfx.plot.main([*files, "--out", str(tmp_path)]) == 0
    for name in ["phi.png", "sweep.png", "adversary.png", "model.png"]:
        assert (tmp_path / name).stat().st_size > 10_000, name


def test_a_result_of_the_wrong_kind_is_refused(tmp_path):
    pytest.importorskip("matplotlib")
    with pytest.raises(ValueError, match="sweep_nominal.json: a sweep result, not a noise table"):
        rfx.plot.phi(RESULTS / "sweep_nominal.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"not": "a list"}')
    with pytest.raises(ValueError, match="not an rfx robust result"):
        rfx.plot.sweep(bad)


def test_the_pendulum_mass_sweep_is_drawn_from_the_example_csv(tmp_path):
    pytest.importorskip("matplotlib")
    csv = RESULTS.parent / "rhucrl_pendulum.csv"
    assert rfx.plot.main([str(csv), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "mass_sweep.png").stat().st_size > 10_000
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="not an rhucrl_pendulum result"):
        rfx.plot.mass_sweep(bad)
