"""The merge's distances between episodes, on hand-made paths with exact numbers."""

import numpy as np

from vgsd_ros.learning.skill_gaps import episode_distances, gap_ratio, nearest_episodes, widest_gap_split


def test_time_aligned_distance_of_equal_and_unequal_lengths():
    a = np.zeros((3, 2))
    b = np.array([[3.0, 4.0]] * 3)  # 5 away at every step
    c = np.array([[0.0, 1.0], [0.0, 2.0]])  # shorter: compared over its 2 frames, 1 and 2 away from a
    equal = episode_distances([a, b, b + [3.0, 4.0]])
    np.testing.assert_allclose(equal, [[0, 5, 10], [5, 0, 5], [10, 5, 0]])
    mixed = episode_distances([a, b, c])
    np.testing.assert_allclose(mixed[0], [0, 5, 1.5])
    np.testing.assert_allclose(mixed[1, 2], (np.hypot(3, 3) + np.hypot(3, 2)) / 2)


def test_gap_ratio_of_two_lines_of_paths():
    # two fans of paths 1 apart within a fan, the fans 10 apart: ratio 10 / 1
    eps = [np.full((4, 1), float(x)) for x in (0, 1, 2, 12, 13, 14)]
    dist = episode_distances(eps)
    assert gap_ratio(dist, np.arange(3), np.arange(3, 6)) == 10.0
    assert gap_ratio(dist, np.array([0]), np.array([3])) is None  # no spacing to measure


def test_gap_ratio_tells_a_cut_fan_from_two_branches():
    from vgsd_ros.learning.skill_gaps import episode_distances, gap_ratio

    r = np.linspace(0, 0.8, 20)[:, None]
    line = lambda deg: r * [np.cos(np.radians(deg)), np.sin(np.radians(deg))]  # noqa: E731
    fan = episode_distances([line(a) for a in np.linspace(-3, 3, 12)])
    assert gap_ratio(fan, np.arange(6), np.arange(6, 12)) < 2.0
    branches = episode_distances([line(a) for a in np.r_[np.linspace(27, 33, 6), np.linspace(-33, -27, 6)]])
    assert gap_ratio(branches, np.arange(6), np.arange(6, 12)) > 7.0
    assert gap_ratio(fan, np.arange(1), np.arange(1, 2)) is None  # no spacing to measure against


def test_widest_gap_split_cuts_the_longest_edge_of_the_spanning_tree():
    # a chain 0-1-2 (1 apart), then 7 further on a chain 9-10 (1 apart): the cut is between 2 and 9
    eps = [np.full((3, 1), float(x)) for x in (10, 0, 9, 1, 2)]
    dist = episode_distances(eps)
    stay, go = widest_gap_split(dist, np.arange(5))
    assert sorted(stay.tolist()) == [0, 2] and sorted(go.tolist()) == [1, 3, 4]
    assert gap_ratio(dist, stay, go) == 7.0
    # a subgroup is split on its own distances, and keeps the group's indices
    stay, go = widest_gap_split(dist, np.array([1, 3, 4]))
    assert sorted(np.r_[stay, go].tolist()) == [1, 3, 4] and min(len(stay), len(go)) == 1
    stay, go = widest_gap_split(dist, np.array([3]))
    assert stay.tolist() == [3] and go.tolist() == []


def test_nearest_episodes_by_time_aligned_distance():
    refs = [np.zeros((4, 2)), np.ones((4, 2))]
    episodes = [np.full((4, 2), 0.9), np.full((4, 2), 0.2), np.full((2, 2), 0.6)]
    np.testing.assert_array_equal(nearest_episodes(episodes, refs), [1, 0, 1])
