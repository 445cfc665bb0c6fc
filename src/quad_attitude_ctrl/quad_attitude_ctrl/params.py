"""Parameters of the attitude controller node: ``controller``, ``schedule``, the laws' gains (the NFTSMC
law, prefix ``nftsmc.``, the baselines of quad_attitude_ctrl.baselines, ``abftsmc.``, ``bsmc.``,
``pid.``: generated from each law's gains dataclass, quad_common.gains; per-axis gains are (phi, theta,
psi) triples), the thrust and desired-angle mapping (``mapping.``), the command filter
(``command_filter.``), ``use_observer`` and the control allocation (``allocation``)."""

from quad_attitude_ctrl.allocation import ALLOCATIONS, RotorAllocator
from quad_attitude_ctrl.command_filter import CommandFilterGains
from quad_attitude_ctrl.inner_loop import InnerLoop
from quad_attitude_ctrl.mapping import TILT_REFERENCES, MappingLimits
from quad_common.laws import LawRegistry
from quad_common.mathops import SCALAR
from quad_common.params import Param, ParamSchema, build
from quad_common.shared_params import model_from_params, timing_from_params

MAPPING_SCHEMA = ParamSchema(
    (
        Param("mapping.vz_min", float, "lower clip of Vz [m/s^2] (must exceed -g)"),
        Param("mapping.vz_max", float, "upper clip of Vz [m/s^2]"),
        Param("mapping.max_tilt", float, "tilt limit of the desired attitude [rad]", low=0.0, high=1.5,
              low_open=True),
        Param("mapping.max_tilt_low_thrust", float, "the bound the tilt limit may rise to when Vz + g < g, so that "
              "the horizontal acceleration g tan(max_tilt) of hover stays available [rad]; 0 = off (a fixed "
              "tilt limit)", low=0.0, high=1.5),
        Param("mapping.tilt_reference", str, "what the tilt of eqs (10)-(11) is taken against: gravity (g, so the "
              "horizontal loop's gain does not depend on what the altitude law learned, e.g. a mass mismatch; "
              "PX4's MPC_ACC_DECOUPLE) or vertical (Vz + g, as printed)", choices=TILT_REFERENCES),
        Param("command_filter.natural_frequency", float, "w_n of the desired-angle filter [rad/s]", low=0.0,
              low_open=True),
        Param("command_filter.damping", float, "zeta of the desired-angle filter", low=0.0, low_open=True),
        Param("command_filter.authority_share", float, "share of the roll / pitch angular acceleration the rotors can "
              "give at the commanded thrust (less the disturbance estimate) that the desired-angle filters' "
              "accelerations may use; 0 = unbounded (the linear filter)", low=0.0, high=1.0),
        Param("use_observer", bool, "compensate the observer's disturbance estimate"),
        Param("allocation", str, "control allocation: prioritized (the command is kept within the rotor limits, "
              "yaw given up first, then thrust; the laws' anti-windup sees what was not delivered) or none "
              "(the paper's: the plant clips each rotor, no law knows)", choices=ALLOCATIONS),
    ),
    (
        lambda v: None if v["mapping.vz_min"] > -v["model.gravity"] else
        ("mapping.vz_min", f"must exceed -g = {-v['model.gravity']!r} so that Vz + g > 0 (eqs 10-11)"),
        lambda v: None if v["mapping.vz_max"] > v["mapping.vz_min"] else
        ("mapping.vz_max", "must exceed mapping.vz_min"),
        lambda v: None if v["mapping.max_tilt_low_thrust"] == 0.0 or v["mapping.max_tilt_low_thrust"] >= v[
            "mapping.max_tilt"] else ("mapping.max_tilt_low_thrust", "must be 0 (off) or >= mapping.max_tilt"),
    ),
)

# The laws of the entry-point group quad.laws.attitude (quad_common.law_plugins), found on first use.
ATTITUDE_LAWS = LawRegistry("attitude")


def attitude_schema() -> ParamSchema:
    return ATTITUDE_LAWS.schema + MAPPING_SCHEMA


def inner_loop_from_params(values, law, ops=SCALAR) -> InnerLoop:
    """The inner loop (mapping, command filter, allocation) around ``law`` (the active attitude law, which
    the node's or the oracle's LawSwitcher holds) from the node's validated parameters."""
    model = model_from_params(values)
    limits = build(MappingLimits, values, "mapping")
    filter_gains = build(CommandFilterGains, values, "command_filter")
    allocator = RotorAllocator(model, ops) if values["allocation"] == "prioritized" else None
    return InnerLoop(model, limits, filter_gains, law, timing_from_params(values).dt, ops,
                     use_observer=values["use_observer"], allocator=allocator)


def __getattr__(name):
    """``ATTITUDE_SCHEMA`` (the name other modules import), built on first use from the installed laws."""
    if name == "ATTITUDE_SCHEMA":
        return attitude_schema()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
