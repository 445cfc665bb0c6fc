"""Every command of ``quad`` given bad input: the documented exit code and one line saying what is wrong,
never a traceback (issue 15: "no traceback reaches a user from any CLI command"). Each case goes through
``cli.main`` (an exception escaping it fails the test); a few run as the real command line in a process
of their own (``python -m quad_cli.cli``, as scripts/quad runs it: that once made ``cli`` a second
module whose error class went uncaught)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A directory of bad inputs: a non-bag, an unfinished run, a finished run, a scenario that is not YAML."""
    root = tmp_path_factory.mktemp("bad")
    (root / "not_a_bag").mkdir()
    (root / "not_a_bag" / "x.txt").write_text("hello")
    (root / "fake.mcap").write_bytes(b"not an mcap file")
    (root / "broken.yaml").write_text("plant: {ros__parameters: [1, 2\n")
    (root / "taken").mkdir()
    finished = root / "finished_run"
    finished.mkdir()
    (finished / "run.json").write_text(json.dumps({"domain_id": 7, "finished": True}))
    orphan = root / "orphan_run"  # its quad run is gone (SIGKILL): run.json still says it is going
    orphan.mkdir()
    (orphan / "run.json").write_text(json.dumps({"domain_id": 7, "finished": False, "launcher_pid": 2 ** 22 + 7}))
    (root / "compare_out").mkdir()
    (root / "compare_out" / "x").write_text("x")
    return root


def cases(root):
    """(argv, exit code, a regex the one line of stderr must match)."""
    r = str(root)
    return [
        # quad run
        (["run", "--set", "plant.duration_s=-1", "--runs-dir", r], 2, r"parameter 'duration_s'.*must be"),
        (["run", "--set", "nope.x=1", "--runs-dir", r], 2, r"unknown node 'nope'"),
        (["run", "--set", "attitude_controller.nftsmc.exponent_q=1.0e+308", "--runs-dir", r], 2, r"exponent_q"),
        (["run", "--scenario", "no-such-scenario", "--runs-dir", r], 2, r"unknown scenario"),
        (["run", "--scenario", f"{r}/broken.yaml", "--runs-dir", r], 2, r"not valid YAML"),
        (["run", "--duration", "abc"], 2, r"invalid float value"),
        (["run", "--run-id", "taken", "--runs-dir", r], 2, r"already exists"),
        (["run", "--run-id", "a/b", "--runs-dir", r], 2, r"not a directory name"),
        (["run", "--in-process", "--run-id", "taken", "--runs-dir", r], 2, r"already exists"),
        (["run", "--runs-dir", f"{r}/broken.yaml/runs"], 2, r"cannot create the runs directory"),
        (["run", "--bogus"], 2, r"unrecognized arguments"),
        (["fly"], 2, r"invalid choice"),
        # quad bag, plot
        (["bag", "info", f"{r}/missing"], 2, r"no such file or directory"),
        (["bag", "info", f"{r}/not_a_bag"], 2, r"is not a bag"),
        (["bag", "info", f"{r}/fake.mcap"], 2, r"MCAP magic"),
        (["bag", "export", f"{r}/not_a_bag", "--format", "csv"], 2, r"is not a bag"),
        (["bag", "export", f"{r}/not_a_bag", "--format", "xml"], 2, r"invalid choice"),
        (["bag", "recover", f"{r}/fake.mcap"], 2, r"not an MCAP file"),
        (["plot", f"{r}/missing"], 2, r"no such file or directory"),
        # quad replay
        (["replay", f"{r}/not_a_bag"], 2, r"is not a bag"),
        (["replay", f"{r}/fake.mcap", "--rate", "0"], 2, r"MCAP magic|--rate"),
        (["replay", "--check", "nobody", f"{r}/not_a_bag"], 2, r"not a controller node|is not a bag"),
        (["replay", f"{r}/not_a_bag", "--domain-id", "999"], 2, r"is not a bag|domain"),
        # quad param
        (["param", "--run", f"{r}/finished_run", "list", "plant"], 2, r"has finished"),
        (["param", "list", "plant", "--run", f"{r}/orphan_run"], 2, r"is gone"),  # options after the action
        (["param", "--run", f"{r}/missing", "get", "plant", "x"], 2, r"cannot read the run's domain"),
        (["param", "--run", f"{r}/finished_run", "set", "attitude_controller", "x", "[1,"], 2, r"has finished"),
        (["param", "frob", "plant"], 2, r"invalid choice"),
        # quad compare
        (["compare", "--schemes", "pid", "pid", "--in-process"], 2, r"names a scheme twice"),
        (["compare", "--duration", "-3", "--in-process"], 2, r"positive number"),
        (["compare", "--out", f"{r}/compare_out", "--in-process"], 2, r"not an empty directory"),
        # quad faults
        (["faults", "--only", "no_such_fault"], 2, r"unknown fault"),
        (["faults", "--jobs", "0"], 2, r"at least 1 fault must run at a time"),
        (["faults", "inject"], 2, r"needs the run directory"),
        (["faults", "inject", f"{r}/finished_run"], 2, r"has finished"),
        (["faults", "inject", f"{r}/orphan_run", "--flood", "confetti"], 2, r"is gone|unknown flood"),
    ]


def run_quad(argv, env=None):
    return subprocess.run([sys.executable, "-m", "quad_cli.cli", *argv], capture_output=True, text=True,
                          timeout=120, env=dict(os.environ, **(env or {})))


def check(argv, code, pattern, returncode, stderr, stdout="") -> str | None:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    if "Traceback" in stderr + stdout:
        return f"quad {' '.join(argv)}: a traceback"
    if returncode != code:
        return f"quad {' '.join(argv)}: exit {returncode}, expected {code}: {lines[-1:]}"
    if len(lines) != 1 or not re.search(pattern, lines[0]):
        return f"quad {' '.join(argv)}: stderr {lines!r} is not one line matching {pattern!r}"
    return None


def test_every_command_refuses_bad_input_with_one_line_and_its_exit_code(files, capsys):
    from quad_cli import cli

    problems = []
    for argv, code, pattern in cases(files):
        returncode = cli.main(argv)
        out = capsys.readouterr()
        problems.append(check(argv, code, pattern, returncode, out.err, out.out))
    # And as processes of their own, the way scripts/quad runs them.
    todo = [case for case in cases(files) if case[0][0] in ("run", "faults")][6::4]
    with ThreadPoolExecutor(max_workers=3) as pool:
        done = list(pool.map(lambda case: run_quad(case[0]), todo))
    problems += [check(argv, code, pattern, r.returncode, r.stderr, r.stdout)
                 for (argv, code, pattern), r in zip(todo, done)]
    assert len(todo) >= 3 and not [p for p in problems if p], "\n".join(p for p in problems if p)
    # Nothing was created where a refused run pointed.
    assert sorted(p.name for p in files.iterdir()) == ["broken.yaml", "compare_out", "fake.mcap", "finished_run",
                                                        "not_a_bag", "orphan_run", "taken"]
    assert not list((files / "taken").iterdir())


def test_an_rmw_that_is_not_installed_is_refused_before_rcl_ends_the_process(tmp_path):
    """Issue 15, item 9: RMW_IMPLEMENTATION=rmw_cyclonedds_cpp made `import rclpy` exit 102 with one rcl line."""
    result = run_quad(["param", "list", "plant"], env={"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"})
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [
        "quad: error: RMW_IMPLEMENTATION=rmw_cyclonedds_cpp is not installed (installed: rmw_fastrtps_cpp); "
        "unset it or set RMW_IMPLEMENTATION=rmw_fastrtps_cpp"]


def test_an_internal_error_is_one_line_naming_the_file_with_the_traceback(tmp_path, monkeypatch, capsys):
    from quad_bringup import run_api
    from quad_cli import cli

    def broken(request):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(run_api, "run_in_process", broken)
    code = cli.main(["run", "--in-process", "--runs-dir", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "internal error ZeroDivisionError: a bug" in err[0]
    log = re.search(r"traceback in (\S+)\)", err[0]).group(1)
    assert "ZeroDivisionError" in open(log).read()
    os.unlink(log)


def test_a_tool_stopped_by_a_signal_while_it_waits_on_the_graph_says_interrupted(tmp_path):
    """SIGTERM to `quad faults burst` (and any tool) while it waited for a run's services: rclpy shut its
    context down and the next rcl call failed, which the user saw as an internal error with a traceback."""
    import signal
    import time

    from quad_bringup.dds import allocate_domain_id

    lease = allocate_domain_id()  # a domain of its own: no graph answers there
    try:
        run_dir = tmp_path / "waiting_run"
        run_dir.mkdir()
        (run_dir / "run.json").write_text(json.dumps({"domain_id": int(lease), "finished": False,
                                                      "launcher_pid": os.getpid()}))
        tool = subprocess.Popen([sys.executable, "-m", "quad_cli.cli", "faults", "burst", str(run_dir), "1"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and tool.poll() is None:  # waiting: its DDS threads exist
                tasks = os.listdir(f"/proc/{tool.pid}/task")
                names = [open(f"/proc/{tool.pid}/task/{t}/comm").read() for t in tasks if os.path.exists(
                    f"/proc/{tool.pid}/task/{t}/comm")]
                if any(name.startswith("dds.") for name in names):
                    break
                time.sleep(0.05)
            assert tool.poll() is None, tool.communicate()
            time.sleep(0.5)  # past rclpy's set-up, into the wait
            tool.send_signal(signal.SIGTERM)
            out, err = tool.communicate(timeout=30)
        finally:
            if tool.poll() is None:
                tool.kill()
                tool.wait()
        assert check(["faults", "burst"], 130, r"^quad: interrupted", tool.returncode, err, out) is None, err
    finally:
        lease.release()
