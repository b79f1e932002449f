import numpy as np
import pytest

from flight.errors import ConfigError
from flight.trajectory.profiles import get_profile, profile_names


def test_hover_matches_thesis_fig_5_1() -> None:
    traj = get_profile("hover")
    assert traj.duration_s == pytest.approx(2.0 + 10.0 + 2.0)
    climb = traj.sample(1.0)
    assert climb.pos_ned_m == pytest.approx([0.0, 0.0, -0.5])
    assert climb.vel_ned_m_s == pytest.approx([0.0, 0.0, -0.5])  # up at 0.5 m/s
    hold = traj.sample(7.0)
    assert hold.pos_ned_m == pytest.approx([0.0, 0.0, -1.0])
    assert hold.vel_ned_m_s == pytest.approx([0.0, 0.0, 0.0])
    down = traj.sample(13.0)
    assert down.vel_ned_m_s[2] == pytest.approx(0.5)
    assert traj.sample(100.0).pos_ned_m == pytest.approx([0.0, 0.0, 0.0])


def test_forward_steps_x_to_6_m() -> None:
    traj = get_profile("forward")
    assert traj.sample(6.9).pos_ned_m[0] == pytest.approx(0.0)
    assert traj.sample(7.1).pos_ned_m == pytest.approx([6.0, 0.0, -1.0])
    assert traj.duration_s == pytest.approx(2 + 5 + 0.001 + 12 + 2)
    ramped = get_profile("forward", x_ramp_s=4.0)
    assert ramped.sample(9.0).pos_ned_m[0] == pytest.approx(3.0)
    assert ramped.sample(9.0).vel_ned_m_s[0] == pytest.approx(1.5)


def test_bad_profile_and_parameters_are_refused() -> None:
    with pytest.raises(ConfigError, match="unknown profile 'hovr'"):
        get_profile("hovr")
    with pytest.raises(ConfigError, match="climb_rate_m_s"):
        get_profile("hover", climb_rate_m_s=0.0)
    with pytest.raises(ConfigError, match="bad parameters"):
        get_profile("hover", altitude=2.0)
    assert {"hover", "forward"} <= set(profile_names())


def test_samples_are_continuous_in_position() -> None:
    traj = get_profile("hover")
    t = np.linspace(0, traj.duration_s, 2001)
    z = np.array([traj.sample(ti).pos_ned_m[2] for ti in t])
    assert np.max(np.abs(np.diff(z))) < 0.01
