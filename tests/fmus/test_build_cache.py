"""The FMU cache: written atomically, stamped last with each FMU's hash, one builder at a time."""

import json
import threading
import time
from pathlib import Path

import pytest

from triwheel.fmus import build
from triwheel.fmus.build import FMUS, ensure_built, up_to_date


@pytest.fixture
def fake_builder(monkeypatch):
    """build_fmu replaced by one that writes a small file slowly (the real one takes ~3 s an FMU)."""
    calls = []

    def fake_build_fmu(spec, out_dir, front_binary=None):
        calls.append(spec.model)
        path = Path(out_dir) / f"{spec.model}.fmu"
        with open(path, "wb") as fh:
            fh.write(b"PK" + spec.model.encode())
            time.sleep(0.05)                 # a window in which a reader could see a half-written file
            fh.write(b"-complete")
        return path, ""
    monkeypatch.setattr(build, "build_fmu", fake_build_fmu)
    monkeypatch.setattr(build.front, "compiled", lambda tmp: (None, "test"))
    return calls


def test_concurrent_builders_build_once_and_all_find_the_whole_build(tmp_path, fake_builder):
    out = tmp_path / "fmus"
    errors = []

    def first_run():
        try:
            ensure_built(out, log=None)
            assert up_to_date(out)
        except BaseException as exc:         # noqa: BLE001 - collected and asserted below
            errors.append(exc)
    threads = [threading.Thread(target=first_run) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert sorted(fake_builder) == sorted(s.model for s in FMUS)     # one build, not three
    assert all((out / f"{s.model}.fmu").read_bytes().endswith(b"-complete") for s in FMUS)
    assert not list(out.glob(".staging-*"))                          # the staging folder is gone


def test_a_truncated_fmu_under_a_valid_stamp_is_not_trusted(tmp_path, fake_builder):
    out = tmp_path / "fmus"
    ensure_built(out, log=None)
    stamp = json.loads((out / "build-stamp.json").read_text())
    assert set(stamp["sha256"]) == {f"{s.model}.fmu" for s in FMUS}
    plant = out / "Plant.fmu"
    plant.write_bytes(plant.read_bytes()[:3])                        # truncated, stamp untouched
    assert not up_to_date(out)
    fake_builder.clear()
    ensure_built(out, log=None)
    assert "Plant" in fake_builder and plant.read_bytes().endswith(b"-complete")
    assert up_to_date(out)


def test_an_interrupted_build_leaves_no_trusted_state(tmp_path, fake_builder, monkeypatch):
    out = tmp_path / "fmus"
    ensure_built(out, log=None)
    real_replace, moved = build.os.replace, []

    def interrupted_replace(src, dst):
        if str(dst).endswith(".fmu") and moved:
            raise KeyboardInterrupt          # Ctrl-C after the first FMU was moved into place
        moved.append(dst)
        real_replace(src, dst)
    monkeypatch.setattr(build.os, "replace", interrupted_replace)
    monkeypatch.setattr(build, "source_digest", lambda: "changed sources")
    with pytest.raises(KeyboardInterrupt):
        build.build_all(out, log=None)
    assert not (out / "build-stamp.json").exists()                  # removed before any FMU moved
    assert not up_to_date(out)
    assert not list(out.glob(".staging-*")) and not list(out.glob(".*.tmp"))
