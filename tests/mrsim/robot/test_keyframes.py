import numpy as np
import pytest

from mrsim.config.scenario import KeyframeSpec
from mrsim.errors import ConfigError
from mrsim.robot.keyframes import check_rate, motion_keyframes, rate_keyframes


@pytest.mark.parametrize("rate", [1.0, 2.0, 4.0, 7.0, 10.0, 20.0])
def test_rate_policy_gives_the_rate_on_average(rate):
    t = np.arange(0, 60, 0.05)  # 20 Hz camera for 60 s
    n = rate_keyframes(t, rate).sum()
    assert abs(n - rate * 60) <= 1


def test_rate_above_camera_rate_is_a_user_error():
    with pytest.raises(ConfigError, match=r"keyframes.rate_hz: 30 is above the camera rate 20 Hz"):
        check_rate(KeyframeSpec(rate_hz=30), 20.0)
    check_rate(KeyframeSpec(rate_hz=20), 20.0)


def test_motion_policy_follows_distance():
    T = np.tile(np.eye(4), (101, 1, 1))
    T[:, 0, 3] = np.linspace(0, 10, 101)  # 10 m in 0.1 m steps
    kf = motion_keyframes(T, 0.5, 90.0)
    assert kf[0] and kf.sum() == 21
