"""One load per FMU per run: a ``triwheel run`` reads each modelDescription.xml at most twice and
reads each archive's entries (the CRC check) once."""

import collections
import zipfile

import fmpy
import pytest

from triwheel.study.cli.main import main

pytestmark = pytest.mark.fmu


def test_a_run_reads_each_model_description_twice_at_most_and_each_archive_once(fmu_dir, tmp_path, monkeypatch):
    md_reads, entry_passes = collections.Counter(), collections.Counter()
    real_open, real_extract, real_testzip = zipfile.ZipFile.open, zipfile.ZipFile.extractall, zipfile.ZipFile.testzip
    real_describe = fmpy.read_model_description

    def counting_open(self, name, *args, **kwargs):
        if (name if isinstance(name, str) else name.filename) == "modelDescription.xml":
            md_reads[self.filename] += 1
        return real_open(self, name, *args, **kwargs)

    def counting_extract(self, *args, **kwargs):
        entry_passes[self.filename] += 1                   # every entry read: its CRC checked
        return real_extract(self, *args, **kwargs)

    def counting_testzip(self):
        entry_passes[self.filename] += 1
        return real_testzip(self)

    def counting_describe(filename, *args, **kwargs):
        md_reads[f"parsed {filename}"] += 1
        return real_describe(filename, *args, **kwargs)
    monkeypatch.setattr(zipfile.ZipFile, "open", counting_open)
    monkeypatch.setattr(zipfile.ZipFile, "extractall", counting_extract)
    monkeypatch.setattr(zipfile.ZipFile, "testzip", counting_testzip)
    monkeypatch.setattr(fmpy, "read_model_description", counting_describe)
    assert main(["run", "--t-end", "0.5", "--out", str(tmp_path / "r"), "--fmu-dir", str(fmu_dir), "-q"]) == 0
    archives = [name for name in entry_passes]
    assert len(archives) == 3 and all(entry_passes[a] == 1 for a in archives), entry_passes
    # per FMU: one read from the archive (its private copy), one parse of the extracted file by fmpy
    assert len(md_reads) == 6 and all(n == 1 for n in md_reads.values()), md_reads
