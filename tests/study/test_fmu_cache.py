"""The FMU cache: one folder per build digest, written atomically, stamped last with each FMU's hash,
one builder at a time, and never built over FMUs triwheel did not make."""

import json
import threading
import time
from pathlib import Path

import pytest

from triwheel.fmus.build import FMUS, Build
from triwheel.study import fmu_cache
from triwheel.study.errors import BadUsageError
from triwheel.study.fmu_cache import ensure_built, up_to_date

DIGEST = "0123456789abcdef" * 4


@pytest.fixture
def fake_builder(monkeypatch, tmp_path):
    """build_all replaced by one that writes small files slowly (the real one takes ~15 s), the
    cache in a folder of the test's."""
    calls = []

    def fake_build_all(out_dir, log=None, standalone=False):
        paths = []
        for spec in FMUS:
            calls.append(spec.model)
            path = Path(out_dir) / f"{spec.model}.fmu"
            with open(path, "wb") as fh:
                fh.write(b"PK" + spec.model.encode())
                time.sleep(0.05)                 # a window in which a reader could see a half-written file
                fh.write(b"-complete")
            paths.append(path)
        return Build(tuple(paths), DIGEST, {})
    monkeypatch.setattr(fmu_cache, "build_all", fake_build_all)
    monkeypatch.setattr(fmu_cache, "current_digest", lambda: DIGEST)
    monkeypatch.setenv(fmu_cache.CACHE_VARIABLE, str(tmp_path / "cache"))
    return calls


def test_the_default_folder_is_keyed_by_the_digest_in_the_cache_root(tmp_path, fake_builder):
    folder = ensure_built()
    assert folder == tmp_path / "cache" / DIGEST[:16]
    assert up_to_date(folder) and ensure_built() == folder
    assert len(fake_builder) == len(FMUS)                            # built once, found the second time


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
    real_replace, moved = fmu_cache.os.replace, []

    def interrupted_replace(src, dst):
        if str(dst).endswith(".fmu") and moved:
            raise KeyboardInterrupt          # Ctrl-C after the first FMU was moved into place
        moved.append(dst)
        real_replace(src, dst)
    monkeypatch.setattr(fmu_cache.os, "replace", interrupted_replace)
    monkeypatch.setattr(fmu_cache, "current_digest", lambda: "changed sources")
    with pytest.raises(KeyboardInterrupt):
        ensure_built(out, log=None)
    assert not (out / "build-stamp.json").exists()                  # removed before any FMU moved
    assert not up_to_date(out, DIGEST) and not up_to_date(out, "changed sources")
    assert not list(out.glob(".staging-*")) and not list(out.glob(".*.tmp"))


def test_a_folder_of_someone_elses_fmus_is_never_built_over(tmp_path, fake_builder):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "Plant.fmu").write_bytes(b"my own plant")
    with pytest.raises(BadUsageError, match="holds FMUs that triwheel did not build .*Plant.fmu"):
        ensure_built(out)
    assert (out / "Plant.fmu").read_bytes() == b"my own plant" and fake_builder == []
