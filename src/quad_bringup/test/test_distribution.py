"""Scenario distributions: members reproducible alone, ranges honoured, the one key table, strict errors."""

from __future__ import annotations

import math
import textwrap
from collections import Counter

import numpy as np
import pytest

from quad_bringup.distribution import TABLE, DistributionError, load_distribution, load_member_config, uniforms
from quad_bringup.graph_config import load_run_config
from quad_cli import cli
from quad_common.params import ParameterError

DIST = """\
distribution:
  scenario: paper
  seed: 3
  disturbance:
    amplitude: [1.0, 3.0]
    frequency_rad_s: {x: [0.4, 1.6], phi: [0.4, 1.6]}
    phase_rad: [0.0, 6.283185307179586]
  gust:
    rms: {x: [0.0, 0.5]}
  mass_scale: [0.8, 1.2]
  inertia_scale: 1.1
  initial_offset:
    position_m: [-0.05, 0.05]
    attitude_rad: {psi: [-0.1, 0.1]}
  trajectories:
    - {name: paper, weight: 1}
    - name: figure8
      weight: 2
      scenario: figure8
      ranges:
        lissajous.base_frequency_rad_s: [0.3, 0.6]
        lissajous.amplitude: [[0.5, 1.0], [0.3, 0.5], 0.0, 0.0]
    - name: hop
      set: {trajectory.type: waypoints, waypoints: {time_s: [0.0, 4.0], x: [0.0, 0.0], y: [0.0, 0.0],
            z: [0.0, 0.5], psi: [0.0, 0.0]}}
"""


@pytest.fixture(scope="module")
def dist_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("dist") / "dist.yaml"
    path.write_text(DIST)
    return path


@pytest.fixture(scope="module")
def dist(dist_file):
    return load_distribution(dist_file)


def _write(tmp_path, text):
    path = tmp_path / "d.yaml"
    path.write_text(textwrap.dedent(text))
    return path


def test_a_member_is_reproducible_alone(dist, dist_file):
    again = load_distribution(dist_file)
    for m in (17, 0, 5):  # any order, from a fresh load
        assert again.member_values(m) == dist.member_values(m)
    assert dist.member_values(17) != dist.member_values(18)
    # counter-based: one key's draw depends on (seed, member, key) alone
    assert np.array_equal(uniforms(3, 17, "mass_scale", 1), uniforms(3, 17, "mass_scale", 1))
    assert not np.array_equal(uniforms(3, 17, "mass_scale", 1), uniforms(3, 17, "inertia_scale", 1))
    assert not np.array_equal(uniforms(3, 17, "mass_scale", 1), uniforms(4, 17, "mass_scale", 1))


def test_changing_one_range_changes_no_other_value(tmp_path, dist):
    other = load_distribution(_write(tmp_path, DIST.replace("mass_scale: [0.8, 1.2]", "mass_scale: [0.9, 1.0]")))
    for m in range(5):
        a, b = dist.member_values(m), other.member_values(m)
        assert a["plant"].pop("uncertainty.mass_scale") != b["plant"].pop("uncertainty.mass_scale")
        assert a == b


def test_drawn_values_lie_in_their_ranges_and_the_rest_keeps_the_scenario(dist):
    base = dist.base_config().node("plant")
    for m in range(40):
        plant = dist.member_values(m)["plant"]
        assert all(1.0 <= a <= 3.0 for a in plant["disturbance.amplitude"])
        freq = plant["disturbance.frequency_rad_s"]
        assert 0.4 <= freq[0] <= 1.6 and 0.4 <= freq[3] <= 1.6 and freq[1:3] == freq[4:6] == [0.8, 0.8]
        assert all(0.0 <= p < 2 * math.pi for p in plant["disturbance.phase_rad"])
        assert 0.0 <= plant["gust.rms"][0] <= 0.5 and plant["gust.rms"][1:] == [0.0] * 5
        assert isinstance(plant["gust.seed"], int)
        assert 0.8 <= plant["uncertainty.mass_scale"] <= 1.2 and plant["uncertainty.inertia_scale"] == 1.1
        state = plant["initial_state"]
        assert all(abs(state[i] - base["initial_state"][i]) <= 0.05 for i in range(3))
        assert abs(state[8] - base["initial_state"][8]) <= 0.1
        assert state[3:8] == base["initial_state"][3:8] and state[9:] == base["initial_state"][9:]


def test_sensor_noise_is_drawn_per_channel_with_one_fresh_seed(tmp_path):
    noisy = load_distribution(_write(tmp_path, DIST.replace("inertia_scale: 1.1", """inertia_scale: 1.1
  sensor_noise:
    position_m: [0.0, 0.01]
    rate_rad_s: {psi: [0.001, 0.002]}
    imu_specific_force_m_s2: 0.05""")))
    seeds = set()
    for m in range(20):
        config = noisy.member_config(m)  # validated by the plant's schema
        plant = config.node("plant")
        assert all(0.0 <= s <= 0.01 for s in plant["noise.odometry.position_std_m"])
        rate = plant["noise.odometry.rate_std_rad_s"]
        assert rate[:2] == [0.0, 0.0] and 0.001 <= rate[2] <= 0.002
        assert plant["noise.imu.linear_acceleration_std_m_s2"] == [0.05, 0.05, 0.05]
        seeds.add(plant["noise.seed"])
    assert len(seeds) == 20  # a realisation per member
    # the seed is keyed by its own name: dropping one noise key leaves it (and every other draw) unchanged
    fewer = load_distribution(_write(tmp_path, DIST.replace("inertia_scale: 1.1", """inertia_scale: 1.1
  sensor_noise:
    position_m: [0.0, 0.01]""")))
    for m in range(5):
        a, b = noisy.member_values(m)["plant"], fewer.member_values(m)["plant"]
        assert a["noise.seed"] == b["noise.seed"]
        assert a["noise.odometry.position_std_m"] == b["noise.odometry.position_std_m"]


def test_trajectories_are_drawn_by_weight_with_their_ranges(dist):
    counts = Counter(dist.trajectory_of(m).name for m in range(3000))
    assert abs(counts["figure8"] / 3000 - 0.5) < 0.03 and abs(counts["paper"] / 3000 - 0.25) < 0.03
    for m in range(60):
        reference = dist.member_values(m).get("reference", {})
        name = dist.trajectory_of(m).name
        if name == "paper":
            assert reference == {}  # the base scenario's own reference
        elif name == "figure8":
            assert reference["trajectory.type"] == "lissajous"
            assert 0.3 <= reference["lissajous.base_frequency_rad_s"] <= 0.6
            amplitude = reference["lissajous.amplitude"]
            assert 0.5 <= amplitude[0] <= 1.0 and 0.3 <= amplitude[1] <= 0.5 and amplitude[2:] == [0.0, 0.0]
        else:
            assert reference["waypoints.z"] == [0.0, 0.5]


def test_every_route_to_a_member_gives_the_same_configuration(dist, dist_file, tmp_path):
    for m in (0, 1, 2):
        via_member = load_member_config(str(dist_file), m, scheme="pid")
        scenario = tmp_path / f"member{m}.yaml"
        scenario.write_text(dist.member_scenario(m))
        via_file = load_run_config(str(scenario), scheme="pid")
        via_layer = dist.member_config(m, load_run_config("paper", scheme="pid"))
        assert via_member.values == via_file.values == via_layer.values


def test_quad_distribution_and_quad_run_with_a_member(dist_file, tmp_path, capsys):
    assert cli.main(["distribution", "check", str(dist_file), "--members", "10"]) == 0
    assert "trajectory figure8: weight 2" in capsys.readouterr().out
    assert cli.main(["distribution", "member", str(dist_file), "2"]) == 0
    assert capsys.readouterr().out.startswith("# Member 2 of the scenario distribution")
    assert cli.main(["run", "--in-process", "--scenario", str(dist_file), "--member", "2", "--duration", "0.2",
                     "--runs-dir", str(tmp_path), "--run-id", "m2", "--quiet"]) == 0
    assert cli.main(["run", "--in-process", "--scenario", str(dist_file), "--quiet", "--runs-dir", str(tmp_path)]) == 2
    assert "is a scenario distribution: choose a member" in capsys.readouterr().err


@pytest.mark.parametrize("change, key, message", [
    (("mass_scale: [0.8, 1.2]", "mass_scale: [1.2, 0.8]"), "distribution.mass_scale", "range [1.2, 0.8] is inverted"),
    (("amplitude: [1.0, 3.0]", "amplitude: {x: [3.0, 1.0]}"), "distribution.disturbance.amplitude.x", "inverted"),
    (("mass_scale: [0.8, 1.2]", "mas_scale: [0.8, 1.2]"), "distribution.mas_scale", "unknown key (known here:"),
    (("amplitude: [1.0, 3.0]", "amplitud: [1.0, 3.0]"), "distribution.disturbance.amplitud",
     "known here: amplitude, frequency_rad_s, phase_rad"),
    (("amplitude: [1.0, 3.0]", "amplitude: {w: [1.0, 3.0]}"), "distribution.disturbance.amplitude.w", "unknown axis"),
    (("mass_scale: [0.8, 1.2]", "mass_scale: [0.0, 1.2]"), "distribution.mass_scale",
     "0.0 is refused by plant.uncertainty.mass_scale: must be float in [1e-12, 10.0]"),
    (("mass_scale: [0.8, 1.2]", "mass_scale: [0.8, .nan]"), "distribution.mass_scale", "must be finite"),
    (("mass_scale: [0.8, 1.2]", "mass_scale: [0.8, 1.2, 1.3]"), "distribution.mass_scale", "must be a range"),
    (("mass_scale: [0.8, 1.2]", "sensor_noise: {position_m: {x: [0.0, 20.0]}}"),
     "distribution.sensor_noise.position_m.x", "is refused by plant.noise.odometry.position_std_m"),
    (("seed: 3", "seed: -1"), "distribution.seed", "must be an integer"),
    (("scenario: paper", "scenario: nowhere"), "distribution.scenario", "unknown scenario 'nowhere'"),
    (("weight: 2", "weight: 0"), "distribution.trajectories[1].weight", "must be a number > 0"),
    (("weight: 2", "wieght: 2"), "distribution.trajectories[1].wieght", "unknown key"),
    (("{name: paper, weight: 1}", "{name: hop, weight: 1}"), "distribution.trajectories[2].name", "unique"),
    (("lissajous.base_frequency_rad_s: [0.3, 0.6]", "lissajous.base_frequncy: [0.3, 0.6]"),
     "distribution.trajectories[1].ranges.lissajous.base_frequncy", "is not a parameter of the reference node"),
    (("lissajous.base_frequency_rad_s: [0.3, 0.6]", "lissajous.base_frequency_rad_s: [0.3, 3.0]"),
     "distribution.trajectories[1]", "(figure8) at the upper ends of its ranges"),
    (("x: [0.0, 0.0], y:", "x: [0.0, 15.0], y:"), "distribution.trajectories[2]", "(hop) at its values"),
])
def test_a_bad_distribution_is_refused_naming_the_key(tmp_path, change, key, message):
    old, new = change
    assert old in DIST
    with pytest.raises(DistributionError) as err:
        load_distribution(_write(tmp_path, DIST.replace(old, new, 1)))
    assert err.value.param == key and message in str(err.value), str(err.value)
    assert isinstance(err.value, ParameterError)  # quad's error handling (exit 2) covers it


def test_an_impossible_trajectory_names_the_limit(tmp_path):
    with pytest.raises(DistributionError) as err:
        load_distribution(_write(tmp_path, DIST.replace("x: [0.0, 0.0], y:", "x: [0.0, 15.0], y:")))
    assert "(waypoints) needs 0.6" in str(err.value) and "ticks beyond it" in str(err.value)
    assert "mapping.max_tilt = 0.6 rad" in str(err.value)


@pytest.mark.parametrize("text, message", [
    ("distribution: [1, 2]\n", "must hold one mapping"),
    ("plant: {ros__parameters: {}}\n", "must hold one mapping"),
    ("distribution: {seed: 0\n", "is not valid YAML"),
])
def test_a_file_that_is_no_distribution_is_refused(tmp_path, text, message):
    with pytest.raises(DistributionError, match=message):
        load_distribution(_write(tmp_path, text))


def test_the_table_maps_every_key_to_a_plant_parameter_or_says_why_not():
    from quad_bringup.graph_config import NODE_BY_NAME

    for row in TABLE:
        assert row.param in NODE_BY_NAME[row.node].full_schema.names
        assert len(row.axes) == len(row.elements)
        if row.reseed:
            assert row.reseed in NODE_BY_NAME[row.node].full_schema.names


@pytest.mark.parametrize("name", ["train.yaml", "test.yaml", "test-rotorpy.yaml"])
def test_every_shipped_distribution_loads_and_builds_its_members(name):
    from quad_bringup.data_files import package_data_dir

    directory = package_data_dir("distributions")
    shipped = sorted(p.name for p in directory.glob("*.yaml"))
    assert name in shipped and len(shipped) == 3  # a new file belongs in this list
    dist = load_distribution(directory / name)
    for member in range(4):  # each member is validated when it is built
        plant = dist.member_config(member).node("plant")
        assert plant["dynamics"] == ("rotorpy" if name == "test-rotorpy.yaml" else "paper")
        assert 0.75 <= plant["uncertainty.mass_scale"] <= 1.25
