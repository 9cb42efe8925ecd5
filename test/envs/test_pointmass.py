import numpy as np
import pytest

from vgsd_ros.data.pointmass_experts import modes, rollout_expert
from vgsd_ros.envs import make_env
from vgsd_ros.envs.pointmass import discretize


def test_dynamics_follow_the_contract():
    env = make_env("pointmass")
    x0 = env.reset(seed=0)
    assert env.joint_names == ("root_x", "root_y")
    assert np.all(np.abs(x0) <= 0.01)
    x1 = env.step(np.array([1.0, -0.5]))
    np.testing.assert_allclose(x1 - x0, [0.025, -0.0125], atol=1e-9)  # 0.25 m/s for 0.1 s
    x2 = env.step(np.array([0.3, 5.0]))  # 0.3 snaps to 0.5; 5 clips to 1
    np.testing.assert_allclose(x2 - x1, [0.0125, 0.025], atol=1e-9)


def test_walls_stop_the_point():
    env = make_env("pointmass")
    env.reset(seed=0)
    for _ in range(60):
        x = env.step(np.array([1.0, 1.0]))
    assert np.all(x <= 1.0) and np.all(x > 0.99)


def test_commands_between_are_the_commands_that_made_the_moves():
    env = make_env("pointmass")
    commands = np.array([[1.0, -0.5], [0.5, 0.0], [-1.0, 1.0]])
    joints = [env.reset(seed=1)] + [env.step(a) for a in commands]
    np.testing.assert_allclose(env.commands_between(np.stack(joints)), commands, atol=1e-9)
    # against a wall the point stops short: the command read is the one that makes the shorter move
    env.set_position(np.array([0.99, 0.0]))
    read = env.commands_between(np.stack([env.joint_positions(), env.step(np.array([1.0, 0.0]))]))
    assert 0.3 < read[0, 0] <= 0.4 and read[0, 1] == 0.0  # at most the 1 cm left to the wall


def test_discretize_levels():
    np.testing.assert_allclose(discretize(np.array([-0.8, -0.2, 0.26, 0.74, 2.0]), 5), [-1, 0, 0.5, 0.5, 1])


def test_bad_actions():
    env = make_env("pointmass")
    env.reset()
    with pytest.raises(ValueError, match="action: expected 2 values, got 3"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0]))


def test_render_top_down():
    env = make_env("pointmass")
    env.reset(seed=0)
    img = env.render(48, 48)
    assert img.shape == (48, 48, 3) and img.dtype == np.uint8
    red = (img[..., 0] > 150) & (img[..., 1] < 100)
    assert red.any()
    cy, cx = np.argwhere(red).mean(0)
    assert abs(cx - 24) < 3 and abs(cy - 24) < 3  # the point starts at the centre


@pytest.mark.parametrize("dist", ["cardinal", "diagonal", "bifurcate", "detour", "stops", "outback"])
def test_experts_reach_their_modes(dist):
    env = make_env("pointmass")
    rng = np.random.default_rng(0)
    for mode in modes(dist):
        path = rollout_expert(env, mode, rng)
        assert path.shape == (51, 2)
        assert np.linalg.norm(path[-1] - mode.waypoints[-1]) < 0.06
        for w in mode.waypoints:  # every waypoint on the way, in turn
            assert np.linalg.norm(path - w, axis=1).min() < 0.06


def test_behaviour_test_priors_differ_where_they_stop_and_in_time():
    env = make_env("pointmass")
    rng = np.random.default_rng(0)
    ends = {m.label: rollout_expert(env, m, rng, angle_jitter_deg=0.0) for m in modes("stops") + modes("outback")}
    assert np.linalg.norm(ends["stops_0_short"][-1]) == pytest.approx(0.4, abs=0.02)
    assert np.linalg.norm(ends["stops_0_long"][-1]) == pytest.approx(0.8, abs=0.02)
    out_and_back = ends["outback_0"]
    assert np.linalg.norm(out_and_back[-1]) < 0.02 and out_and_back[:, 0].max() == pytest.approx(0.5, abs=0.02)
    assert np.argmax(out_and_back[:, 0]) == pytest.approx(20, abs=1)  # out at full speed, then back


@pytest.mark.parametrize("layout", ["rays", "arcs", "returns"])
def test_random_layouts_are_drawn_from_their_seed_off_the_grid(layout):
    """Three modes at least 60° apart, the same for the same seed, others for another; a free
    mover glides along them straight at a constant speed, whatever angle (no 45° grid)."""
    from vgsd_ros.data.pointmass_experts import GLIDE_SPEED, MAX_SPEED, glide_path

    a, b = modes(layout, seed=1), modes(layout, seed=2)
    assert len(a) == 3 and [m.label for m in a] == [m.label for m in modes(layout, seed=1)]
    assert [m.label for m in a] != [m.label for m in b]
    first = np.array([np.degrees(np.arctan2(*m.waypoints[0][::-1])) % 360 for m in a])
    gaps = np.diff(np.sort(np.r_[first, first.min() + 360]))
    assert gaps.min() >= 55  # arcs leave up to 40° to the side of their chord, which is ≥ 60° apart
    rng = np.random.default_rng(0)
    for m in a:
        path = glide_path(m, rng, 50, 0.1, angle_jitter_deg=0.0)
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        speed = GLIDE_SPEED * MAX_SPEED * 0.1
        assert steps.max() <= speed + 1e-9  # a step that turns at a waypoint is shorter as the crow flies
        assert np.mean(np.isclose(steps[steps > 1e-9], speed)) > 0.75
        assert np.linalg.norm(path[-1] - m.waypoints[-1]) < 0.02  # every layout ends within its 50 steps
    if layout == "rays":
        lengths = [np.linalg.norm(m.waypoints[-1]) for m in a]
        assert all(0.5 <= r <= 0.9 for r in lengths)


def test_a_free_prior_is_written_to_a_bag(tmp_path):
    from vgsd_ros.data.bag_reader import read_prior
    from vgsd_ros.data.prior import write_pointmass_prior

    bag = write_pointmass_prior("rays", 6, tmp_path / "rays", seed=3, mover="free")
    prior = read_prior(bag, topic="joint_states")
    assert len(prior.episodes) == 6 and sorted(set(prior.labels)) == sorted(m.label for m in modes("rays", seed=3))
    with pytest.raises(ValueError, match="mover: expected one of robot, free"):
        write_pointmass_prior("rays", 6, tmp_path / "x", mover="flying")
