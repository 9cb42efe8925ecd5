"""Network weights as a UInt8MultiArray (msg_adapters/weights.py), with rclpy's classes and rosbags'."""

import numpy as np
import pytest

from msg_adapters import WEIGHTS_FORMAT, rclpy_types, rosbags_types, weights_from_msg, weights_spec, weights_to_msg

TYPES = {"rclpy": rclpy_types(), "rosbags": rosbags_types()}


def _weights() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    return {
        "net.0.weight": rng.normal(size=(4, 3)).astype(np.float32),
        "net.0.bias": rng.normal(size=4).astype(np.float32),
        "scale": np.array(2.5),  # float64, no dimensions
        "steps": np.array([3, 7], dtype=np.int64),
    }


@pytest.fixture(params=sorted(TYPES))
def types(request):
    return TYPES[request.param]


def test_weights_round_trip_exactly(types):
    w = _weights()
    msg = weights_to_msg(w, types)
    assert msg.layout.dim[0].label == WEIGHTS_FORMAT and msg.layout.dim[0].size == 4
    back = weights_from_msg(msg, weights_spec(w))
    assert list(back) == list(w)
    for name in w:
        assert back[name].dtype == w[name].dtype and back[name].shape == w[name].shape
        np.testing.assert_array_equal(back[name], w[name])


def test_weights_of_another_network_are_refused(types):
    w = _weights()
    msg = weights_to_msg(w, types)
    spec = weights_spec(w)
    with pytest.raises(ValueError, match=r"net.0.weight is \(\(4, 3\), 'float32'\), expected \(\(5, 3\)"):
        weights_from_msg(msg, {**spec, "net.0.weight": ((5, 3), "float32")})
    with pytest.raises(ValueError, match=r"missing \['net.1.bias'\]"):
        weights_from_msg(msg, {**spec, "net.1.bias": ((4,), "float32")})
    with pytest.raises(ValueError, match=r"unexpected \['steps'\]"):
        weights_from_msg(msg, {k: v for k, v in spec.items() if k != "steps"})


def test_malformed_messages_are_refused(types):
    msg = weights_to_msg(_weights(), types)
    msg.layout.dim[0].label = "pickle"
    with pytest.raises(ValueError, match="expected format vgsd_weights/1, got 'pickle'"):
        weights_from_msg(msg)
    short = weights_to_msg(_weights(), types)
    short.data = short.data[:-4]
    with pytest.raises(ValueError, match="holds 4 in"):
        weights_from_msg(short)
    with pytest.raises(ValueError, match="non-finite"):
        weights_to_msg({"w": np.array([np.nan], np.float32)}, types)
    with pytest.raises(ValueError, match="expected one of float32"):
        weights_to_msg({"w": np.zeros(2, np.float16)}, types)


def test_weights_survive_cdr_serialisation():
    """As DDS carries them: serialised to CDR and back (rosbags' Jazzy typestore)."""
    from msg_adapters.types import default_typestore

    store = default_typestore()
    w = _weights()
    raw = store.serialize_cdr(weights_to_msg(w, TYPES["rosbags"]), "std_msgs/msg/UInt8MultiArray")
    back = weights_from_msg(store.deserialize_cdr(raw, "std_msgs/msg/UInt8MultiArray"), weights_spec(w))
    np.testing.assert_array_equal(back["net.0.weight"], w["net.0.weight"])
