"""evaluation.metrics on hand-made paths, with the numbers worked out by hand."""

import numpy as np
import pytest

from vgsd_ros.evaluation.metrics import (
    RETURN_RADIUS,
    evaluate_skills,
    mode_mean_paths,
    path_distance,
    returns_to_start,
    timed_distance,
)


def line(end, steps=50, hold=0):
    """From the origin to ``end`` in ``steps`` equal steps, then ``hold`` steps standing still."""
    t = np.linspace(0, 1, steps + 1)[:, None]
    return np.concatenate([t * np.asarray(end, float), np.repeat(np.asarray(end, float)[None], hold, 0)])


def test_path_distance_is_the_larger_mean_nearest_point_distance():
    a = np.array([[0.0, 0.0], [1.0, 0.0]])
    b = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    # a's points all lie on b (0); b's nearest in a: 0, 0, 1 → mean 1/3
    assert path_distance(a, b) == pytest.approx(1 / 3)
    assert path_distance(b, a) == pytest.approx(1 / 3)
    assert path_distance(a, a) == 0.0


def test_timed_distance_compares_the_same_steps():
    a = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    b = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])  # the same points, one step late
    assert path_distance(a, b) == 0.0
    assert timed_distance(a, b) == pytest.approx((0 + 1 + 1) / 3)


def test_returns_to_start():
    out_and_back = np.concatenate([line([0.5, 0], 20), line([0.5, 0], 20)[::-1][1:]])
    assert returns_to_start(out_and_back)
    assert not returns_to_start(line([0.5, 0], 40))  # out and stay
    assert not returns_to_start(np.zeros((41, 2)))  # never left
    # not out far enough
    assert not returns_to_start(np.concatenate([line([2 * RETURN_RADIUS, 0], 5), np.zeros((1, 2))]))


def test_mode_mean_paths_cut_to_the_common_length_and_averaged():
    eps = [line([1, 0], 4), line([1, 1], 2)[:3], line([0, 1], 4)]
    means = mode_mean_paths(eps, ["a", "a", "b"])
    np.testing.assert_allclose(means["a"], [[0, 0], [0.375, 0.25], [0.75, 0.5]])
    assert list(means) == ["a", "b"]
    with pytest.raises(ValueError, match="no labelled episodes"):
        mode_mean_paths(eps, [None, None, None])


def test_evaluate_skills_coverage_consistency_and_order_in_time():
    back = np.concatenate([line([0.5, 0], 20), line([0.5, 0], 20)[::-1][1:], np.zeros((10, 2))])  # 50 steps
    modes = {"east": line([0.8, 0], 32, hold=18), "west": line([-0.8, 0], 32, hold=18), "back": back}
    late = np.concatenate([np.zeros((10, 2)), back[:-10]])  # back's points, 10 steps late
    rollouts = {
        0: [modes["east"], modes["east"] + [0, 0.05], line([0.4, 0], 32, hold=18)],  # 2 of 3 follow east
        1: [modes["west"]],
        2: [back],
        3: [late],  # the same set of points as back, out of time
    }
    m = evaluate_skills(rollouts, modes, {0: [1.0, 2.0, 3.0]})
    by = {s["skill"]: s for s in m["skills"]}
    assert by[0]["mode"] == "east" and by[0]["consistency"] == pytest.approx(2 / 3)
    assert by[0]["mean_intrinsic_reward"] == pytest.approx(2.0) and by[1]["mean_intrinsic_reward"] is None
    assert by[1]["mode"] == "west" and by[1]["consistency"] == 1.0 and by[1]["path_distance"] == 0.0
    assert by[2]["mode"] == "back"
    assert path_distance(late, back) == 0.0 and by[3]["mode"] is None  # scored step by step
    assert m["timed_modes"] == ["back"]
    assert m["coverage"] == 1.0
    assert m["consistency"] == pytest.approx((2 / 3 + 1 + 1 + 0) / 4)
    assert m["modes"]["back"]["skills"] == [2] and m["modes"]["east"]["best_skill"] == 0
    # nothing follows anything: coverage 0
    none = evaluate_skills({0: [np.zeros((51, 2))]}, modes)
    assert none["coverage"] == 0.0 and none["consistency"] == 0.0 and none["skills"][0]["mode"] is None


def turned(path, deg):
    r = np.radians(deg)
    return path @ np.array([[np.cos(r), np.sin(r)], [-np.sin(r), np.cos(r)]])


def test_a_reach_some_degrees_off_its_mode_does_not_follow_it():
    """A 0.85 m reach along 210° and rollouts turned from it: 3° (the prior's own jitter) follows
    it, 8° and 10° (a skill gone to the nearest command it can give) do not."""
    mode = turned(line([0.85, 0], 43, hold=7), 210)
    m = evaluate_skills({0: [turned(mode, 3)], 1: [turned(mode, 8)], 2: [turned(mode, 10)]}, {"ray_210": mode})
    assert [s["mode"] for s in m["skills"]] == ["ray_210", None, None]
