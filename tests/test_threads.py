"""The network's thread count: the decision (pure, on injected affinity / quota / load values), the cgroup
readers on fake cgroup trees, and ``--threads`` / ``UPATHFINDER_THREADS`` reaching ``torch.get_num_threads()``
in a fresh process."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import upathfinder
import upathfinder.cpus as C
from upathfinder.errors import InputError

SRC = str(Path(upathfinder.__file__).resolve().parents[1])


@pytest.mark.parametrize("cpus, online, load, want", [
    (2, 2, 0.0, 2),     # quiet: every usable CPU (the best fixed setting there)
    (2, 2, 0.4, 2),
    (2, 2, 1.0, 1),     # one of two CPUs busy
    (2, 2, 1.75, 1),    # the machine: two busy processes
    (2, 2, 11.0, 1),    # far over-subscribed: never 0
    (8, 8, 3.0, 5),
    (8, 8, 7.6, 1),
    (4, 64, 16.0, 3),   # 4 of 64 cores, host a quarter busy: our share of the load is 1
    (4, 64, 70.0, 1),
    (4, 4, None, 4),    # no load average (not Linux): every usable CPU
    (1, 1, 0.0, 1),
])
def test_choose_threads(cpus, online, load, want):
    assert C.choose_threads(cpus, online, load) == want


@pytest.mark.parametrize("affinity, quota, want", [(8, None, 8), (8, 2.0, 2), (8, 2.5, 2), (8, 0.3, 1),
                                                   (2, 16.0, 2), (1, None, 1)])
def test_count_usable(affinity, quota, want):
    assert C.count_usable(affinity, quota) == want


def test_cgroup_v2_tightest_limit_on_the_path(tmp_path):
    leaf = tmp_path / "a" / "b"
    leaf.mkdir(parents=True)
    (tmp_path / "cpu.max").write_text("max 100000\n")
    (tmp_path / "a" / "cpu.max").write_text("300000 100000\n")
    (leaf / "cpu.max").write_text("150000 100000\n")
    proc = tmp_path / "cgroup"
    proc.write_text("0::/a/b\n")
    assert C.cgroup_cpu_limit(tmp_path, proc) == 1.5
    (leaf / "cpu.max").write_text("max 100000\n")
    assert C.cgroup_cpu_limit(tmp_path, proc) == 3.0
    (tmp_path / "a" / "cpu.max").write_text("max 100000\n")
    assert C.cgroup_cpu_limit(tmp_path, proc) is None


def test_cgroup_v1_cfs_quota(tmp_path):
    cpu = tmp_path / "cpu,cpuacct" / "docker" / "x"
    cpu.mkdir(parents=True)
    (cpu / "cpu.cfs_quota_us").write_text("200000\n")
    (cpu / "cpu.cfs_period_us").write_text("100000\n")
    proc = tmp_path / "cgroup"
    proc.write_text("4:memory:/docker/x\n3:cpu,cpuacct:/docker/x\n")
    assert C.cgroup_cpu_limit(tmp_path, proc) == 2.0
    (cpu / "cpu.cfs_quota_us").write_text("-1\n")
    assert C.cgroup_cpu_limit(tmp_path, proc) is None
    assert C.cgroup_cpu_limit(tmp_path / "missing", tmp_path / "missing") is None


def test_explicit_beats_the_variable_beats_auto():
    env = {C.THREADS_ENV: "3", "OMP_NUM_THREADS": "2"}
    assert C.thread_setting(1, env) == (1, "--threads")
    assert C.thread_setting(None, env) == (3, C.THREADS_ENV)
    assert C.thread_setting(None, {"OMP_NUM_THREADS": "2"}) == (None, "OMP_NUM_THREADS")
    assert C.thread_setting(None, {}) == (None, "auto")
    for bad in ("0", "-1", "two", "1.5"):
        with pytest.raises(InputError, match=C.THREADS_ENV):
            C.thread_setting(None, {C.THREADS_ENV: bad})


def test_auto_on_this_machine_follows_the_injected_load(monkeypatch):
    monkeypatch.setattr(C, "usable_cpus", lambda: 4)
    monkeypatch.setattr(C.os, "cpu_count", lambda: 4)
    monkeypatch.setattr(C, "load_average", lambda: 6.0)
    assert C.decide_threads(None, {}) == (1, "auto")
    monkeypatch.setattr(C, "load_average", lambda: 0.1)
    assert C.decide_threads(None, {}) == (4, "auto")


def _threads_in_fresh_process(tmp_path, extra_args, env_threads):
    grid = np.zeros((16, 16), bool)
    grid[4:12, 8] = True
    upathfinder.write_map(tmp_path / "m.map", grid)
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", C.THREADS_ENV)}
    env["PYTHONPATH"] = os.pathsep.join([SRC, env.get("PYTHONPATH", "")])
    if env_threads is not None:
        env[C.THREADS_ENV] = str(env_threads)
    code = ("import sys, torch; from upathfinder.cli.main import main; rc = main(sys.argv[1:]); "
            "from upathfinder.nn.threads import thread_source; "
            "print('THREADS', rc, torch.get_num_threads(), thread_source())")
    out = subprocess.run([sys.executable, "-c", code, "plan", str(tmp_path / "m.map"), "--start", "0,0",
                          "--goal", "15,15", "--planner", "upath", "--backend", "torch", *extra_args],
                         capture_output=True, text=True, env=env, timeout=600)
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("THREADS")]
    assert line, out.stderr
    _, rc, n, source = line[0].split()
    return int(rc), int(n), source


def test_flag_and_variable_reach_torch(tmp_path):
    assert _threads_in_fresh_process(tmp_path, ["--threads", "3"], None) == (0, 3, "--threads")
    assert _threads_in_fresh_process(tmp_path, [], 3) == (0, 3, C.THREADS_ENV)
    assert _threads_in_fresh_process(tmp_path, ["--threads", "2"], 3) == (0, 2, "--threads")  # the flag wins
    rc, n, source = _threads_in_fresh_process(tmp_path, [], None)
    assert rc == 0 and source == "auto" and 1 <= n <= C.usable_cpus()


def test_bad_threads_flag_is_one_line_exit_2(tmp_path, capsys):
    from upathfinder.cli.main import main

    grid = np.zeros((8, 8), bool)
    upathfinder.write_map(tmp_path / "m.map", grid)
    assert main(["plan", str(tmp_path / "m.map"), "--start", "0,0", "--goal", "7,7", "--threads", "0"]) == 2
    assert capsys.readouterr().err.strip() == "upathfinder: error: --threads must be >= 1, got 0"
