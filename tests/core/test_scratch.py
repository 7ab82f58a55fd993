"""Temporary folders: removed at exit, and those of a process killed outright removed by the next."""

import os
import signal
import subprocess
import sys
import textwrap

import pytest

from triwheel.core import scratch

pytestmark = pytest.mark.skipif(os.name == "nt", reason="owner files need fcntl (POSIX)")

_MAKE = textwrap.dedent("""
    import os, signal, sys
    from triwheel.core.scratch import make_folder
    folder = make_folder("triwheel_probe_", within=sys.argv[1])
    open(os.path.join(folder, "payload"), "w").write("x")
    print(folder, flush=True)
    if sys.argv[2] == "kill":
        os.kill(os.getpid(), signal.SIGKILL)       # no atexit, no clean-up: the folder stays
    sys.stdin.readline()                           # "wait": alive until told to end
""")


def _make(where, how):
    return subprocess.Popen([sys.executable, "-c", _MAKE, str(where), how], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)


def test_folders_of_a_killed_process_are_removed_by_the_next(tmp_path):
    alive = _make(tmp_path, "wait")
    try:
        kept = alive.stdout.readline().strip()
        killed = _make(tmp_path, "kill")
        left = killed.stdout.readline().strip()
        assert killed.wait(timeout=60) == -signal.SIGKILL and os.path.isdir(left)
        (tmp_path / "triwheel_not_ours").mkdir()      # no owner file: someone else's, never touched
        assert scratch.remove_left_behind(tmp_path) == [left]
        assert os.path.isdir(kept) and (tmp_path / "triwheel_not_ours").is_dir()
    finally:
        alive.communicate("\n", timeout=60)
    assert alive.returncode == 0 and not os.path.exists(kept)        # removed at its own exit


def test_make_folder_looks_for_folders_left_behind_once_per_place(tmp_path, monkeypatch):
    seen = []
    monkeypatch.setattr(scratch, "remove_left_behind", seen.append)
    monkeypatch.setattr(scratch, "_SWEPT", set())
    folders = [scratch.make_folder("triwheel_probe_", within=tmp_path) for _ in range(2)]
    try:
        assert seen == [tmp_path]
        assert all(os.path.isfile(os.path.join(f, scratch.OWNER_FILE)) for f in folders)
        assert not any(name.startswith(".pending-") for name in os.listdir(tmp_path))
    finally:
        for f in folders:
            scratch.remove_folder(f)
    assert os.listdir(tmp_path) == []


def test_a_prefix_that_the_sweep_would_not_know_is_refused(tmp_path):
    with pytest.raises(ValueError, match="must start with 'triwheel_'"):
        scratch.make_folder("other_", within=tmp_path)
