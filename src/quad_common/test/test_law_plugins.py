"""Laws found through entry points (quad_common.law_plugins): what is found, what is refused and how the
refusal names the plugin; a switch to a law that fails its trial is refused at runtime. Without ROS: each
test installs small distributions (a dist-info directory with entry_points.txt) on a temporary path."""

from __future__ import annotations

import importlib
import math
import sys
import textwrap

import pytest

from quad_common import law_plugins
from quad_common.law_api import AttitudeInputs
from quad_common.law_plugins import LawPluginError, discover

GOOD = '''
from dataclasses import dataclass

from quad_common.gains import Gains, gain
from quad_common.law_api import LawSpec


@dataclass(frozen=True)
class KGains(Gains):
    k: tuple = gain((1.0, 1.0, 1.0), "gain (phi, theta, psi)", low=0.0)


class Law:
    def __init__(self, gains):
        self.gains = gains

    def update(self, inputs, dt):
        return tuple(-k * (e - d) for k, e, d in zip(self.gains.k, inputs.eta, inputs.eta_d))

    def reset(self):
        pass

    def align(self, previous_output, inputs):
        pass

    def anti_windup(self, excess):
        pass

    def set_gains(self, gains):
        self.gains = gains


LAW = LawSpec(NAME, "a stand-in", KGains, lambda gains, context: Law(gains))
'''


@pytest.fixture
def site(tmp_path, monkeypatch):
    """Install distributions on a fresh sys.path entry; the plugin cache is emptied before and after."""
    monkeypatch.syspath_prepend(str(tmp_path))
    law_plugins._CACHE.clear()
    modules = []

    def install(dist: str, module: str, source: str, names=("mine",), group="quad.laws.attitude"):
        modules.append(module)
        sys.modules.pop(module, None)  # each test's module of that name is its own
        (tmp_path / f"{module}.py").write_text(textwrap.dedent(source))
        info = tmp_path / f"{dist}-1.0.dist-info"
        info.mkdir()
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 1.0\n")
        (info / "entry_points.txt").write_text(f"[{group}]\n" + "".join(f"{n} = {module}:LAW\n" for n in names))
        importlib.invalidate_caches()

    yield install
    law_plugins._CACHE.clear()
    for module in modules:
        sys.modules.pop(module, None)


def good(name="mine", body=GOOD):
    return f"NAME = {name!r}\n" + body


def test_the_projects_own_laws_come_through_their_entry_points():
    law_plugins._CACHE.clear()
    found = {p.spec.name: p.origin for p in discover("attitude")}
    assert set(found) >= {"nftsmc", "abftsmc", "bsmc", "pid"}
    assert "quad_attitude_ctrl" in found["nftsmc"].replace("-", "_")


def test_a_third_party_law_is_found_and_names_its_distribution(site):
    site("thirdparty", "thirdparty_law", good())
    found = {p.spec.name: p.origin for p in discover("attitude")}
    assert "mine" in found and "thirdparty 1.0" in found["mine"]


def test_a_plugin_that_fails_to_import_is_named(site):
    site("broken", "broken_law", "import does_not_exist\n")
    with pytest.raises(LawPluginError, match=r"'mine = broken_law:LAW' of broken 1.0 fails to import: "
                                             r"ModuleNotFoundError"):
        discover("attitude")


@pytest.mark.parametrize("replace,problem", [
    (('gain((1.0, 1.0, 1.0), "gain (phi, theta, psi)", low=0.0)', 'gain((-1.0, 1.0, 1.0), "gain", low=0.0)'),
     "it declares its parameters badly: the default of field 'mine.k' breaks its own rule"),
    (('gain((1.0, 1.0, 1.0), "gain (phi, theta, psi)", low=0.0)', '(1.0, 1.0, 1.0)'),
     r"it declares its parameters badly: field 'k' is not declared with quad_common.gains.gain\(\)"),
    (("return tuple(-k", "raise RuntimeError('boom'); return tuple(-k"), "a trial update .* RuntimeError: boom"),
    (("return tuple(-k", "return (float('nan'), 0.0, 0.0) or tuple(-k"), r"a trial update .* output\[0\] = nan"),
    (("    def anti_windup(self, excess):\n        pass\n", ""), "its law lacks anti_windup"),
])
def test_a_plugin_that_declares_badly_or_fails_its_trial_is_refused_and_named(site, replace, problem):
    old, new = replace
    assert old in GOOD
    site("badlaw", "bad_law", good(body=GOOD.replace(old, new)))
    with pytest.raises(LawPluginError, match=f"'mine = bad_law:LAW' of badlaw 1.0 is refused: {problem}"):
        discover("attitude")


def test_two_plugins_with_the_same_name_are_refused_naming_both(site):
    site("first", "first_law", good())
    site("second", "second_law", good())
    with pytest.raises(LawPluginError, match=r"two attitude law plugins are named 'mine', refused") as refused:
        discover("attitude")
    assert "of first 1.0" in str(refused.value) and "of second 1.0" in str(refused.value)


def test_a_plugin_may_not_take_a_builtin_name_or_a_reserved_prefix(site):
    site("clash", "clash_law", good("pid"), names=("pid",))
    with pytest.raises(LawPluginError, match="two attitude law plugins are named 'pid'.*clash 1.0"):
        discover("attitude")
    law_plugins._CACHE.clear()


def test_a_reserved_prefix_is_refused(site):
    site("reserved", "reserved_law", good("mapping"), names=("mapping",))
    with pytest.raises(LawPluginError, match="cannot prefix its parameters"):
        discover("attitude")


def test_a_name_mismatch_is_refused(site):
    site("mismatch", "mismatch_law", good("other"))
    with pytest.raises(LawPluginError, match="named 'other', its entry point 'mine'"):
        discover("attitude")


def test_a_runtime_switch_to_a_law_that_fails_its_trial_is_refused_and_the_old_law_keeps_flying(site):
    """The law passes the hover trial at start-up but gives NaN at a large roll: a switch there is
    refused, the parameters stay as they were, and a later switch at hover is taken."""
    from quad_attitude_ctrl.params import ATTITUDE_LAWS
    from quad_bringup.graph_config import NODE_BY_NAME, load_run_config
    from quad_common.laws import LawSwitcher

    site("fragile", "fragile_law", good(body=GOOD.replace(
        "return tuple(-k", "return (math.nan,) * 3 if abs(inputs.eta[0]) > 0.5 else tuple(-k").replace(
        "from dataclasses", "import math\nfrom dataclasses")))
    config = load_run_config("paper")
    values = config.node("attitude_controller")
    assert values["mine.k"] == [1.0, 1.0, 1.0]  # its gains are parameters, with their declared defaults
    switcher = LawSwitcher(ATTITUDE_LAWS, NODE_BY_NAME["attitude_controller"].full_schema, values, dt=0.002)
    zero3 = (0.0, 0.0, 0.0)
    tilted = AttitudeInputs((0.8, 0.0, 0.0), zero3, zero3, zero3, zero3, zero3, 0.0)
    previous = switcher.active.update(tilted, 0.002)
    switcher.request({"controller": "mine"})
    record = switcher.apply_pending(10, previous, tilted, align=False)
    assert record["refused"] == "mine" and "[0] = nan" in record["reason"]
    assert switcher.active_name == "nftsmc" and switcher.values["controller"] == "nftsmc"
    level = AttitudeInputs(zero3, zero3, zero3, zero3, zero3, zero3, 0.0)
    switcher.request({"controller": "mine"})
    record = switcher.apply_pending(11, switcher.active.update(level, 0.002), level, align=False)
    assert "refused" not in record and switcher.active_name == "mine"
    assert all(math.isfinite(u) for u in switcher.active.update(level, 0.002))


def test_the_cli_names_a_broken_plugin_in_one_line_before_anything_starts(site, capsys):
    from quad_cli import cli

    site("broken", "broken_cli_law", "raise RuntimeError('no')\n")
    assert cli.main(["run", "--in-process", "--duration", "0.01", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "'mine = broken_cli_law:LAW' of broken 1.0 fails to import: RuntimeError: no" in err
    law_plugins._CACHE.clear()
    assert cli.main(["laws", "attitude"]) == 2


def test_the_gains_are_declared_once_and_the_shipped_files_do_not_repeat_them():
    """A gain's only declaration is its gains dataclass: no shipped parameter file sets one, so a run's
    value of every gain is the declared default, and every gain of the project's laws says its source."""
    from quad_bringup.graph_config import CONFIG_DIR, NODE_BY_NAME, load_run_config
    from quad_common.gains import gain_params
    from quad_common.params import read_parameter_file

    law_plugins._CACHE.clear()
    config = load_run_config("paper")
    for node, loop in (("altitude_controller", "altitude"), ("position_controller", "position"),
                       ("attitude_controller", "attitude")):
        names = [p.spec.name for p in discover(loop)]
        shipped = read_parameter_file(CONFIG_DIR / NODE_BY_NAME[node].config_file)[node]
        assert not [k for k in shipped if k.split(".")[0] in names], node
        for plugin in discover(loop):
            for p in gain_params(plugin.spec.gains, plugin.spec.name):
                assert config.node(node)[p.name] == p.check(p.default)
                assert "; " in p.description, p.name  # "<what> [unit]; <source>"
