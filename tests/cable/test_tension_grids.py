"""The all-tension length quadrature's grid follows the cables that need it.

A batch shares one grid, refined at the ends for the strongest boundary layer in it. Two
kinds of cable used to refine it for all (measured on the 6x4 kit: half the quadrature
work, ~400 MB for one batch of re-hung halves): a taut span's weightless chord at
H = ``TAUT_H`` (k L ~ 1e16, but no boundary layer at all) and a few cables with strong
layers among many without (``beam._split_layers`` gives those a grid of their own). A
slack cable whose warm start is a taut span's ``TAUT_H`` starts from the parabola.
"""

from __future__ import annotations

import numpy as np
import pytest

from flexplan.cable import beam, solve_length, solve_shape
from flexplan.constants import TAUT_H
from tests.cable.test_beam import EI, MG, _fine_length, _tension_batch


def _stack(*batches):
    return {k: np.concatenate([np.broadcast_to(b[k], b["span"].shape) for b in batches])
            for k in batches[0]}


def _ply_like(n, seed):
    """Slack tension cables as in a ply: spans 5..15 cm, small rises, self-weight, end
    slopes within 0.3, k L 2.5 .. 100."""
    rng = np.random.default_rng(seed)
    span = rng.uniform(0.05, 0.15, n)
    return dict(span=span, rise=rng.uniform(-0.1, 0.1, n) * span, q=np.full(n, MG), EI=EI,
                H=EI * (10 ** rng.uniform(0.4, 2.0, n) / span) ** 2,
                slope0=rng.uniform(-0.3, 0.3, n), slope1=rng.uniform(-0.3, 0.3, n),
                free0=rng.random(n) < 0.3, free1=rng.random(n) < 0.3)


def _strong_layers(n, seed):
    """Tension cables with k L 1e4 .. 1e6 and end slopes that jump: ~20 halvings."""
    return _tension_batch(n, seed=seed, free=False, kl=(4.0, 6.0))


def test_a_split_grid_gives_the_shared_grids_lengths_and_derivatives(monkeypatch):
    args = _stack(_ply_like(600, seed=5), _strong_layers(12, seed=6))
    split = solve_shape(**args)
    quad = split._tension_quad
    assert quad.parts, "the batch must be split"
    nodes = sum(p.zp.size for _, p in quad.parts)
    assert [len(i) for i, _ in quad.parts] == [600, 12]
    monkeypatch.setattr(beam, "_SPLIT_NODES", np.inf)
    shared = solve_shape(**args)
    assert not shared._tension_quad.parts
    assert nodes < (2.0 / 3.0) * shared._tension_quad.zp.size  # the rule of _split_layers
    np.testing.assert_allclose(split.length(), shared.length(), rtol=2e-15, atol=0)
    a, b = split.sensitivities(), shared.sensitivities()
    for name in ("dlength_dH", "dlength_dslope0", "dlength_dslope1", "dmoment0_dH",
                 "dmoment1_dslope0"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12,
                                   atol=1e-14 * np.max(np.abs(getattr(b, name))),
                                   err_msg=name)
    # both against the independent fine quadrature (a sample: it is slow)
    pick = np.r_[0:600:60, 600:612:3]
    fine = _fine_length(solve_shape(**{k: v[pick] for k, v in args.items()}))
    assert np.max(np.abs(split.length()[pick] / fine - 1.0)) < 1e-11


def test_a_weightless_chord_does_not_refine_the_grid():
    """A taut span's chord (q = 0, zero moments, H = TAUT_H): gamma = delta = 0, so no
    boundary layer; the batch keeps the grid it has without it, and the chord's length
    is the chord."""
    args = _tension_batch(40, seed=2)
    alone = solve_shape(**args)._tension_quad
    chord = dict(span=0.12, rise=0.03, q=0.0, EI=EI, H=TAUT_H, slope0=0.0, slope1=0.0,
                 free0=True, free1=True)
    both = solve_shape(**_stack(args, {k: np.array([v]) for k, v in chord.items()}))
    quad = both._tension_quad
    assert not quad.parts
    assert quad.grid.tau.size == alone.grid.tau.size
    assert both.length()[-1] == pytest.approx(np.hypot(0.12, 0.03), rel=1e-15)
    np.testing.assert_array_equal(both.length()[:-1], alone.length)


def test_a_taut_spans_force_as_guess_starts_from_the_parabola():
    """Cables slack again after being taut (their guess: TAUT_H): the warm solve converges
    to the cold solution in no more steps than the cold start, not by walking down from
    1e30 N in clipped Newton steps."""
    args = _tension_batch(20, seed=9, kl=(0.5, 1.5))
    args["q"] = np.full(20, MG)
    H = args.pop("H")
    fabric = solve_shape(H=H, **args).length()
    cold = solve_length(length=fabric, **args)
    guess = 1.01 * H
    marked = np.arange(20) % 4 == 0
    guess[marked] = TAUT_H
    warm = solve_length(length=fabric, H_guess=guess, **args)
    assert warm.ok.all() and not warm.taut.any()
    # H is known to the length tolerance over d length / dH (stiff cables: loosely)
    dl_dh = solve_shape(H=H, **args).sensitivities().dlength_dH
    assert np.all(np.abs((warm.H - cold.H) * dl_dh) <= 2e-12 * fabric)
    assert np.all(warm.iterations[marked] <= cold.iterations[marked])


def test_a_weightless_chord_does_not_refine_the_general_grid():
    """The same chord in a batch that takes the general path (one cable in compression):
    the composite grid is the one of the batch without it."""
    args = _stack(_ply_like(30, seed=4), {k: np.array([v]) for k, v in dict(
        span=0.1, rise=0.0, q=MG, EI=EI, H=-0.1, slope0=0.1, slope1=-0.1, free0=False,
        free1=False).items()})
    alone = solve_shape(**args)
    chord = dict(span=0.12, rise=0.03, q=0.0, EI=EI, H=TAUT_H, slope0=0.0, slope1=0.0,
                 free0=True, free1=True)
    both = solve_shape(**_stack(args, {k: np.array([v]) for k, v in chord.items()}))
    assert both._fit is None, "the batch must take the general path"
    grids = [[b.grid.tau.size for b in sh._length_nodes[1]] for sh in (alone, both)]
    assert grids[0] == grids[1]
    assert both.length()[-1] == pytest.approx(np.hypot(0.12, 0.03), rel=1e-15)
    np.testing.assert_allclose(both.length()[:-1], alone.length(), rtol=1e-15, atol=0)
