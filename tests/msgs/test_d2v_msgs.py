"""Network configuration <-> Float64MultiArray and assignment <-> Int64MultiArray."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray, Int64MultiArray

from hybridnet_core.configuration.moead import Configuration, ParetoPoint
from msgs_py.d2v_msgs import (
    Assignment,
    NetworkConfig,
    assignment_from_msg,
    assignment_to_msg,
    network_config_from_msg,
    network_config_to_msg,
)
from msgs_py.encoding import MAX_ID, MessageError

finite = st.floats(0.0, 1e9)


def wire(msg: object) -> object:
    return deserialize_message(serialize_message(msg), type(msg))


@st.composite
def configs(draw: st.DrawFn) -> NetworkConfig:
    ids = draw(st.lists(st.integers(0, MAX_ID), unique=True, max_size=8))
    t = len(ids)
    points = tuple(
        ParetoPoint(
            num_uavs=draw(st.integers(1, 50)),
            power_w=np.array(draw(st.lists(st.floats(0.0, 10.0), min_size=t, max_size=t))),
            ert_s=draw(finite),
            ec_j=draw(finite),
            ee=draw(st.floats(-1e3, 1e3) | st.just(math.inf)),  # +inf: (49) unbounded
        )
        for _ in range(draw(st.integers(1, 6)))
    )
    chosen = draw(st.integers(0, len(points) - 1))
    x = points[chosen].num_uavs
    coord = st.floats(-1e6, 1e6, allow_subnormal=False)
    known = draw(st.booleans())  # False: a configuration of the first layout
    start = draw(st.lists(st.tuples(coord, coord, coord), min_size=x, max_size=x))
    return NetworkConfig(
        configuration=Configuration(
            front=points, chosen=points[chosen], gamma=draw(st.floats(0.0, 1.0))
        ),
        tdcc_ids=np.array(ids, dtype=np.int64),
        e_max_j=draw(st.floats(1.0, 1e8)),
        uav_start_xyz=np.array(start, dtype=float).reshape(-1, 3) if known else np.zeros((0, 3)),
    )


def assert_same_config(a: NetworkConfig, b: NetworkConfig) -> None:
    np.testing.assert_array_equal(a.tdcc_ids, b.tdcc_ids)
    assert (a.e_max_j, a.chosen_index, a.num_uavs) == (b.e_max_j, b.chosen_index, b.num_uavs)
    assert a.configuration.gamma == b.configuration.gamma
    assert len(a.configuration.front) == len(b.configuration.front)
    for p, q in zip(a.configuration.front, b.configuration.front, strict=True):
        assert (p.num_uavs, p.ert_s, p.ec_j, p.ee) == (q.num_uavs, q.ert_s, q.ec_j, q.ee)
        assert isinstance(q.num_uavs, int)
        np.testing.assert_array_equal(p.power_w, q.power_w)
    assert b.configuration.chosen is b.configuration.front[b.chosen_index]
    np.testing.assert_array_equal(a.power_w, b.power_w)
    assert b.uav_start_xyz.shape == a.uav_start_xyz.shape
    np.testing.assert_array_equal(a.uav_start_xyz, b.uav_start_xyz)


@settings(max_examples=60, deadline=None)
@given(configs())
def test_network_config_round_trip(config: NetworkConfig) -> None:
    msg = wire(network_config_to_msg(config))
    f, t = len(config.configuration.front), config.tdcc_ids.size
    u = config.uav_start_xyz.shape[0]
    assert u in (0, config.num_uavs) and config.has_uav_start == (u > 0)
    assert [(d.label, d.size) for d in msg.layout.dim] == [("row", 1 + f + u), ("field", 4 + t)]
    head = list(msg.data[: 4 + t])
    assert head[:4] == [
        config.num_uavs,
        config.configuration.gamma,
        config.e_max_j,
        config.chosen_index,
    ]
    assert head[4:] == config.tdcc_ids.tolist()
    # The UAV rows: marker 0, u_j, zero padding.
    table = np.asarray(msg.data).reshape(1 + f + u, 4 + t)
    np.testing.assert_array_equal(table[1 + f :, 0], 0.0)
    np.testing.assert_array_equal(table[1 + f :, 1:4], config.uav_start_xyz)
    np.testing.assert_array_equal(table[1 + f :, 4:], 0.0)
    assert_same_config(config, network_config_from_msg(msg))


@settings(max_examples=30, deadline=None)
@given(configs())
def test_first_layout_still_decodes(config: NetworkConfig) -> None:
    """A message without UAV rows (the layout before them) decodes with no UAV positions."""
    msg = network_config_to_msg(config)
    f, width = len(config.configuration.front), msg.layout.dim[1].size
    msg.layout.dim[0].size = 1 + f
    msg.layout.dim[0].stride = (1 + f) * width
    msg.data = msg.data[: (1 + f) * width]
    back = network_config_from_msg(msg)
    assert back.uav_start_xyz.shape == (0, 3) and not back.has_uav_start
    assert_same_config(replace(config, uav_start_xyz=np.zeros((0, 3))), back)


def one_point_config(**overrides: object) -> NetworkConfig:
    point = ParetoPoint(2, np.array([0.1, 0.2]), 100.0, 5e4, 0.7)
    other = ParetoPoint(3, np.array([0.3, 0.1]), 80.0, 6e4, 0.6)
    fields = {
        "configuration": Configuration(front=(point, other), chosen=point, gamma=0.5),
        "tdcc_ids": np.array([17, 4]),
        "e_max_j": 2e5,
        "uav_start_xyz": np.array([[10.0, 20.0, 30.0], [40.0, 50.0, 60.0]]),
    }
    fields.update(overrides)
    return NetworkConfig(**fields)  # type: ignore[arg-type]


def edited(config: NetworkConfig, row: int, col: int, value: float) -> Float64MultiArray:
    msg = network_config_to_msg(config)
    width = msg.layout.dim[1].size
    msg.data[row * width + col] = value
    return msg


def test_chosen_point_may_be_an_equal_copy() -> None:
    cfg = one_point_config().configuration
    copy = ParetoPoint(3, np.array([0.3, 0.1]), 80.0, 6e4, 0.6)
    config = one_point_config(
        configuration=Configuration(cfg.front, copy, 0.5), uav_start_xyz=np.zeros((3, 3))
    )
    assert config.chosen_index == 1 and config.num_uavs == 3


def test_uav_positions_are_checked() -> None:
    with pytest.raises(MessageError, match=r"one position per chosen UAV \(2\) or none") as err:
        one_point_config(uav_start_xyz=np.zeros((3, 3)))
    assert err.value.field == "network_config.uav_start_xyz"
    with pytest.raises(MessageError, match="UAV 1: must be finite"):
        one_point_config(uav_start_xyz=np.array([[0.0, 0.0, 0.0], [0.0, np.inf, 0.0]]))
    with pytest.raises(MessageError, match=r"must have shape \(n, 3\)"):
        one_point_config(uav_start_xyz=np.zeros((2, 2)))
    # Rows 3 and 4 are the UAV rows of one_point_config() (header, two front points).
    with pytest.raises(MessageError, match="UAV 1: padding must be 0"):
        network_config_from_msg(edited(one_point_config(), 4, 5, 1.0))
    with pytest.raises(MessageError, match="UAV 0: must be finite") as err:
        network_config_from_msg(edited(one_point_config(), 3, 2, np.nan))
    assert err.value.field == "network_config.uav_start_xyz"
    # A UAV row that lost its marker is read as a front row, and rejected as one.
    with pytest.raises(MessageError, match="must be an integer") as err:
        network_config_from_msg(edited(one_point_config(), 4, 0, 7.5))
    assert err.value.field == "network_config.front.num_uavs"


@pytest.mark.parametrize(
    ("row", "col", "value", "field", "match"),
    [
        (0, 3, 2.0, "network_config.chosen", r"must index the front \(0..1\)"),
        (0, 3, 0.5, "network_config.chosen", "must be an integer"),
        (0, 0, 5.0, "network_config.num_uavs", "differs from the chosen front point's 2"),
        (0, 1, 1.5, "network_config.gamma", r"must be in \[0, 1\]"),
        (0, 2, 0.0, "network_config.e_max_j", "must be finite and > 0"),
        (0, 4, 4.0, "network_config.tdcc_id", "duplicate GD id"),
        (1, 0, 0.0, "network_config.front[0].num_uavs", "must be an integer >= 1"),
        (2, 1, np.nan, "network_config.front", "front point 1: must be finite"),
        (1, 5, -0.1, "network_config.front[0].power_w", "TDCC 4: must be >= 0"),
    ],
)
def test_bad_network_config_is_named(
    row: int, col: int, value: float, field: str, match: str
) -> None:
    with pytest.raises(MessageError, match=match) as err:
        network_config_from_msg(edited(one_point_config(), row, col, value))
    assert err.value.field == field


def test_network_config_layout_is_checked() -> None:
    msg = network_config_to_msg(one_point_config())
    msg.data = msg.data[:-1]
    with pytest.raises(MessageError, match="inconsistent array lengths"):
        network_config_from_msg(msg)
    header_only = network_config_to_msg(one_point_config())
    header_only.layout.dim[0].size = 1
    header_only.layout.dim[0].stride = header_only.layout.dim[1].size
    header_only.data = header_only.data[: header_only.layout.dim[1].size]
    with pytest.raises(MessageError, match="at least one front row"):
        network_config_from_msg(header_only)
    narrow = Float64MultiArray()
    narrow.layout.dim = network_config_to_msg(one_point_config()).layout.dim
    narrow.layout.dim[1].size, narrow.layout.dim[1].stride = 3, 3
    narrow.layout.dim[0].stride = 3 * narrow.layout.dim[0].size
    narrow.data = [1.0] * (3 * narrow.layout.dim[0].size)
    with pytest.raises(MessageError, match="must be 4 \\+ the number of TDCCs"):
        network_config_from_msg(narrow)


def test_config_checks_power_lengths_and_membership() -> None:
    cfg = one_point_config().configuration
    with pytest.raises(MessageError, match=r"must have shape \(3,\)"):
        one_point_config(tdcc_ids=np.array([1, 2, 3]))
    stranger = ParetoPoint(9, np.array([0.0, 0.0]), 1.0, 1.0, 1.0)
    with pytest.raises(MessageError, match="is not a point of the front"):
        one_point_config(configuration=Configuration(cfg.front, stranger, 0.5))
    with pytest.raises(MessageError, match="needs at least one point"):
        one_point_config(configuration=Configuration((), stranger, 0.5))


@st.composite
def assignments(draw: st.DrawFn) -> Assignment:
    ids = draw(st.lists(st.integers(0, MAX_ID), unique=True, max_size=30))
    uav = draw(st.lists(st.integers(0, 64), min_size=len(ids), max_size=len(ids)))
    return Assignment(tdcc_ids=np.array(ids, dtype=np.int64), uav_of_tdcc=np.array(uav))


@settings(max_examples=60, deadline=None)
@given(assignments())
def test_assignment_round_trip(assignment: Assignment) -> None:
    msg = wire(assignment_to_msg(assignment))
    assert isinstance(msg, Int64MultiArray)
    assert [(d.label, d.size) for d in msg.layout.dim] == [
        ("tdcc", assignment.tdcc_ids.size),
        ("field", 2),
    ]
    back = assignment_from_msg(msg)
    np.testing.assert_array_equal(back.tdcc_ids, assignment.tdcc_ids)
    np.testing.assert_array_equal(back.uav_of_tdcc, assignment.uav_of_tdcc)


def test_bad_assignments_are_rejected() -> None:
    good = Assignment(tdcc_ids=np.array([3, 8]), uav_of_tdcc=np.array([0, 1]))
    msg = assignment_to_msg(good)
    msg.data = msg.data[:3]
    with pytest.raises(MessageError, match="inconsistent array lengths"):
        assignment_from_msg(msg)
    msg = assignment_to_msg(good)
    msg.data[3] = -1
    with pytest.raises(MessageError, match="TDCC 8: must be >= 0"):
        assignment_from_msg(msg)
    msg = assignment_to_msg(good)
    msg.data[2] = 3
    with pytest.raises(MessageError, match="duplicate GD id"):
        assignment_from_msg(msg)
    with pytest.raises(MessageError, match="inconsistent lengths: tdcc_id 2, uav 1"):
        Assignment(tdcc_ids=np.array([3, 8]), uav_of_tdcc=np.array([0]))


def test_front_ee_may_be_unbounded_but_not_nan() -> None:
    cfg = one_point_config()
    front = cfg.configuration.front
    inf_point = replace(front[0], ee=math.inf)  # a one-point front: (49) unbounded
    ok = replace(cfg, configuration=Configuration((inf_point, *front[1:]), inf_point, 0.5))
    back = network_config_from_msg(network_config_to_msg(ok))
    assert math.isinf(back.configuration.front[0].ee)
    for bad in (math.nan, -math.inf):
        point = replace(front[0], ee=bad)
        with pytest.raises(MessageError, match="ee"):
            replace(cfg, configuration=Configuration((point, *front[1:]), point, 0.5))
