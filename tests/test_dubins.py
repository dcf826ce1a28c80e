"""guidance.dubins: every word lands on the goal pose, and the shortest is the known one where it is known."""
from __future__ import annotations

import math

import numpy as np
import pytest

from guidance.dubins import dubins_paths, sample


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def test_every_word_flown_from_the_start_lands_on_the_goal_pose_with_the_radius_kept():
    rng = np.random.default_rng(7)
    words: dict[str, int] = {}
    for _ in range(300):
        start, goal = rng.uniform(-150.0, 150.0, 2), rng.uniform(-150.0, 150.0, 2)
        psi0, psi1 = rng.uniform(-math.pi, math.pi, 2)
        radius = float(rng.uniform(5.0, 50.0))
        paths = dubins_paths(start, psi0, goal, psi1, radius)
        assert [p.length_m for p in paths] == sorted(p.length_m for p in paths)
        assert paths[0].length_m >= math.hypot(*(goal - start)) - 1e-9
        for p in paths:
            words[p.word] = words.get(p.word, 0) + 1
            pts, hdg = sample(p, 1.0)
            assert math.hypot(*(pts[-1] - goal)) < 1e-6 and abs(_wrap(hdg[-1] - psi1)) < 1e-9, p
            assert np.allclose(pts[0], start) and hdg[0] == psi0
            step = np.hypot(*np.diff(pts, axis=0).T)
            assert step.max() <= 1.0 + 1e-9
            # no sharper turn than the radius: a chord `step` long turns the heading by at most 2 asin(step / 2r)
            assert np.all(np.abs(np.diff(hdg)) <= 2.0 * np.arcsin(step / (2.0 * radius)) + 1e-9)
            # the samples' arc length is the word's length (chords of at most 1 m on a radius >= 5 m)
            assert step.sum() == pytest.approx(p.length_m, rel=2e-3)
    assert set(words) == {"LSL", "RSR", "LSR", "RSL", "RLR", "LRL"}


def test_known_shortest_paths():
    r = 10.0
    # straight ahead: the straight line itself
    best = dubins_paths((0.0, 0.0), 0.0, (50.0, 0.0), 0.0, r)[0]
    assert best.length_m == pytest.approx(50.0) and best.lengths_m[1] == pytest.approx(50.0)
    # the point two radii to starboard, heading back: one half circle to starboard (a +1 turn, psi increasing)
    best = dubins_paths((0.0, 0.0), 0.0, (0.0, 2.0 * r), math.pi, r)[0]
    assert best.length_m == pytest.approx(math.pi * r) and best.turns[0] == 1
    # the same to port
    best = dubins_paths((0.0, 0.0), 0.0, (0.0, -2.0 * r), math.pi, r)[0]
    assert best.length_m == pytest.approx(math.pi * r) and best.turns[0] == -1
    # a quarter circle to starboard: from heading north to heading east, one radius north and east
    best = dubins_paths((0.0, 0.0), 0.0, (r, r), 0.5 * math.pi, r)[0]
    assert best.length_m == pytest.approx(0.5 * math.pi * r)
    # the goal behind, same heading, close: a loop (no shorter path exists than the turn-round's)
    best = dubins_paths((0.0, 0.0), 0.0, (-5.0, 0.0), 0.0, r)[0]
    assert best.length_m > 2.0 * math.pi * r - 5.0


def test_far_apart_every_turn_straight_turn_word_exists():
    rng = np.random.default_rng(3)
    for _ in range(50):
        psi0, psi1 = rng.uniform(-math.pi, math.pi, 2)
        words = {p.word for p in dubins_paths((0.0, 0.0), psi0, (0.0, 45.0), psi1, 10.0)}
        assert {"LSL", "RSR", "LSR", "RSL"} <= words


def test_a_bad_radius_or_step_is_refused():
    with pytest.raises(ValueError, match="radius_m"):
        dubins_paths((0.0, 0.0), 0.0, (10.0, 0.0), 0.0, 0.0)
    with pytest.raises(ValueError, match="step_m"):
        sample(dubins_paths((0.0, 0.0), 0.0, (10.0, 0.0), 0.0, 5.0)[0], -1.0)
