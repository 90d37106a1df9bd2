"""Closed-loop figures draw mean ± σ only when it describes the seeds (issue 30: notebook 07's pendulum
seeds swing up in mirror images, and their mean ± σ was a flat line inside an axis-wide band)."""

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from quantgraph.studies.plotting import median_seed, plot_closed_loops, seeds_agree  # noqa: E402


def _mirror(seeds=4, steps=41):
    t = np.linspace(0.0, 1.0, steps)
    sign = np.where(np.arange(seeds) % 2 == 0, 1.0, -1.0)[:, None]
    theta = np.pi * (1 + sign * t)             # θ from π to 2π or to 0: both upright, mirror images
    return theta


def test_mirror_image_seeds_do_not_agree_and_identical_ones_do():
    theta = _mirror()
    assert not seeds_agree([theta])
    same = np.repeat(theta[:1], 4, axis=0)
    assert seeds_agree([same]) and seeds_agree([same + 1e-9 * np.arange(4)[:, None]])


def test_the_median_seed_is_the_one_nearest_the_median():
    values = np.array([[0.0, 1.0, 2.0], [0.0, 1.1, 2.1], [0.0, 5.0, 9.0]])
    assert median_seed([values]) == 1


def test_split_seeds_are_drawn_one_by_one(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    theta = _mirror()
    xs = np.stack([theta, np.gradient(theta, axis=1)], axis=2)
    us = np.zeros((4, theta.shape[1] - 1, 1))
    calls = []
    original = plt.Axes.fill_between
    plt.Axes.fill_between = lambda self, *a, **k: calls.append(a) or original(self, *a, **k)
    try:
        path = plot_closed_loops({"GroverMin": (xs, us)}, ("θ", "ω"), 0.1, tmp_path / "split.png")
        assert path.stat().st_size > 0 and not calls          # no band for seeds that split
        plot_closed_loops({"GroverMin": (xs[:1].repeat(4, 0), us)}, ("θ", "ω"), 0.1, tmp_path / "same.png")
        assert calls                                           # a band where they agree
    finally:
        plt.Axes.fill_between = original
