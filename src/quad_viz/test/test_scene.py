"""The pure scene (quad_viz.scene): geometry from the mixer, the pacing, the histories and the path ahead."""

from __future__ import annotations

import math

import pytest

from quad_common.model import QuadrotorParams, mix
from quad_viz import scene
from quad_viz.scene import (
    ARROW,
    CYLINDER,
    LINE_LIST,
    LINE_STRIP,
    PathAhead,
    SceneBuilder,
    SceneConfig,
    SimRatePacer,
    commanded_thrust,
)

NS = 1_000_000_000
MODEL = QuadrotorParams()
CONFIG = SceneConfig(arm_length=MODEL.arm_length, mass=MODEL.mass, gravity=MODEL.gravity, trail_s=1.0, behind_s=0.5,
                     ahead_s=0.3, thrust_arrow_m=0.3)


def _flat(points):
    return [c for p in points for c in p]


def _by_name(frame):
    return {(m.namespace, m.id): m for m in frame.markers}


def test_rotor_places_produce_the_mixers_torques():
    """A force f_i = Kp w_i^2 along +z at each drawn rotor place gives the body torque the wrench carries for
    that command, (l u2, l u3): the picture has the rotors where eq (7) (corrected) puts them."""
    l = MODEL.arm_length
    markers = {m.id: m for m in scene.vehicle_markers(CONFIG) if m.namespace == "rotors"}
    assert sorted(markers) == [1, 2, 3, 4] and all(m.kind == CYLINDER for m in markers.values())
    for squares in ((1.0e4, 2.0e4, 3.0e4, 4.0e4), (4.1e4, 3.9e4, 4.0e4, 4.2e4)):
        u1, u2, u3, _ = mix(MODEL, *squares)
        forces = {i: MODEL.thrust_factor * w for i, w in zip((1, 2, 3, 4), squares)}
        torque_x = sum(markers[i].position[1] * f for i, f in forces.items())
        torque_y = sum(-markers[i].position[0] * f for i, f in forces.items())
        assert torque_x == pytest.approx(l * u2, rel=1e-12)
        assert torque_y == pytest.approx(l * u3, rel=1e-12)
        assert sum(forces.values()) == pytest.approx(u1, rel=1e-12)
    assert markers[scene.FRONT_ROTOR].position[0] == pytest.approx(l)  # the red one is in front (+x)
    assert markers[scene.FRONT_ROTOR].color == scene.FRONT_ROTOR_COLOR
    arms = next(m for m in scene.vehicle_markers(CONFIG) if m.namespace == "arms")
    assert arms.kind == LINE_LIST and len(arms.points) == 4  # two segments: rotors 1-3 and 2-4
    assert all(m.frame_id == "base_link" for m in scene.vehicle_markers(CONFIG))


def test_pacer_gives_rate_frames_per_simulated_second_on_outer_ticks():
    pacer = SimRatePacer(30.0)
    outer_ticks = [k * 10_000_000 for k in range(301)]  # 100 Hz for 3 s
    due = [t for t in outer_ticks if pacer.due(t)]
    assert len(due) == 91  # 0 and then one in each of the 90 slots of 1/30 s
    assert due[:4] == [0, 40_000_000, 70_000_000, 100_000_000]
    assert all(b - a <= 40_000_000 for a, b in zip(due, due[1:]))
    assert not pacer.due(due[-1])  # the same stamp again: same slot
    assert pacer.due(0)  # time went back (a replay starting over): due at once


@pytest.mark.parametrize("rate", [0.0, -1.0, math.nan])
def test_pacer_refuses_a_rate_that_is_not_positive(rate):
    with pytest.raises(ValueError):
        SimRatePacer(rate)


def test_commanded_thrust_is_eq9():
    vx, vy, vz = 0.3, -0.2, 1.5
    thrust = commanded_thrust(MODEL.mass, MODEL.gravity, vx, vy, vz)
    assert math.hypot(*thrust) == pytest.approx(MODEL.mass * math.sqrt(vx**2 + vy**2 + (vz + MODEL.gravity)**2))
    assert commanded_thrust(MODEL.mass, MODEL.gravity, 0.0, 0.0, 0.0) == (0.0, 0.0, MODEL.mass * MODEL.gravity)


def test_frame_carries_pose_trail_reference_and_thrust():
    builder = SceneBuilder(CONFIG)
    hover = commanded_thrust(MODEL.mass, MODEL.gravity, 0.0, 0.0, 0.0)
    frames = []
    for k in range(60):  # 2 s at 30 Hz
        t_ns = round(k * NS / 30)
        position = (0.1 * k, 0.0, 1.0)
        frames.append(builder.frame(t_ns, position, (0.0, 0.0, 0.0, 1.0), (0.1 * k, 0.5, 1.0), hover,
                                    ahead=((9.0, 9.0, 9.0),)))
    last = frames[-1]
    assert last.translation == (5.9, 0.0, 1.0) and last.rotation == (0.0, 0.0, 0.0, 1.0)
    m = _by_name(last)
    trail = m[("trail", 0)]
    assert trail.kind == LINE_STRIP and trail.frame_id == "world"
    # The trail keeps a position every history_step_s = 0.1 s (every third frame at 30 Hz) of the last
    # trail_s = 1 s, and ends at the newest: frames 30, 33, ..., 57 and 59.
    assert trail.points == tuple((0.1 * k, 0.0, 1.0) for k in (*range(30, 58, 3), 59))
    behind = m[("reference_behind", 0)].points  # behind_s = 0.5 s: frames 45, ..., 57 and 59
    assert behind == tuple((0.1 * k, 0.5, 1.0) for k in (*range(45, 58, 3), 59))
    assert _by_name(frames[0])[("trail", 0)].points == ((0.0, 0.0, 1.0),)  # the first frame: one point
    assert m[("reference_ahead", 0)].points == ((5.9, 0.5, 1.0), (9.0, 9.0, 9.0))  # from the reference on
    assert m[("reference", 0)].position == (5.9, 0.5, 1.0)
    thrust = m[("thrust", 0)]
    assert thrust.kind == ARROW and thrust.points[0] == (5.9, 0.0, 1.0)
    assert thrust.points[1] == pytest.approx((5.9, 0.0, 1.0 + CONFIG.thrust_arrow_m))  # hover: thrust_arrow_m up
    assert len(last.markers) == len(frames[0].markers) == 11  # the same markers (ns, id) every frame
    assert len({(x.namespace, x.id) for x in last.markers}) == 11


def test_path_ahead_evaluates_each_sample_once():
    calls = []

    def position_at(t):
        calls.append(t)
        return (t, 2 * t, 0.0)

    path = PathAhead(position_at, ahead_s=0.3, step_s=0.1)
    assert _flat(path.points(0.0)) == pytest.approx([0.1, 0.2, 0.0, 0.2, 0.4, 0.0, 0.3, 0.6, 0.0])
    assert _flat(path.points(0.04)) == pytest.approx([0.1, 0.2, 0.0, 0.2, 0.4, 0.0, 0.3, 0.6, 0.0])
    assert _flat(path.points(0.15)) == pytest.approx([0.2, 0.4, 0.0, 0.3, 0.6, 0.0, 0.4, 0.8, 0.0])
    assert calls == pytest.approx([0.1, 0.2, 0.3, 0.4])  # 0.4 added once, nothing evaluated twice
    assert path.points(10.0)[0] == pytest.approx((10.1, 20.2, 0.0))  # a jump: the stale samples are dropped
    with pytest.raises(ValueError):
        PathAhead(position_at, ahead_s=1.0, step_s=0.0)
