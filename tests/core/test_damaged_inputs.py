"""Damaged FMUs and system files are refused before a run, with the file named (exit 2)."""

import shutil
import zipfile
from pathlib import Path

import pytest

from triwheel.core import ssp
from triwheel.core.errors import BadSystemError
from triwheel.core.fmi import FmuLibrary
from triwheel.core.ssp import read_system, write_ssp
from triwheel.study.cli.main import main
from triwheel.study.section_v.scenario import section_v_system

pytestmark = pytest.mark.fmu


def _zero_middle(src: Path, dst: Path) -> None:
    data = bytearray(src.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 4096] = bytes(4096)          # inside the binary's deflate data
    dst.write_bytes(bytes(data))


def test_validate_reports_a_zeroed_middle_as_damaged(fmu_dir, tmp_path, capsys):
    bad = tmp_path / "Plant.fmu"
    _zero_middle(fmu_dir / "Plant.fmu", bad)
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "damaged FMU archive" in err and str(bad) in err and "Traceback" not in err


def test_corrupt_deflate_data_in_the_model_description_is_refused(fmu_dir, tmp_path):
    bad = tmp_path / "Plant.fmu"
    with zipfile.ZipFile(fmu_dir / "Plant.fmu") as zf:
        info = zf.getinfo("modelDescription.xml")
    data = bytearray((fmu_dir / "Plant.fmu").read_bytes())
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    data[start + 10:start + 60] = b"\xff" * 50                 # garbage in the compressed stream
    bad.write_bytes(bytes(data))
    with pytest.raises(BadSystemError, match="damaged FMU archive"):
        FmuLibrary().load(bad)


def test_a_run_with_a_damaged_fmu_exits_2_before_touching_results(fmu_dir, tmp_path, capsys):
    folder = tmp_path / "sys"
    folder.mkdir()
    fmus = {}
    for name in ("KinematicCompensator", "DynamicController", "Plant"):
        fmus[name] = folder / f"{name}.fmu"
        shutil.copy(fmu_dir / f"{name}.fmu", fmus[name])
    _zero_middle(fmu_dir / "Plant.fmu", fmus["Plant"])
    ssp_file = write_ssp(section_v_system(), tmp_path / "damaged.ssp", fmus)
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").write_text("earlier results\n")
    assert main(["run", str(ssp_file), "--t-end", "0.1", "--no-progress", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "damaged FMU archive" in err and "Traceback" not in err
    assert (out / "results.csv").read_text() == "earlier results\n"     # untouched


def test_a_missing_fmu_source_is_an_error_not_triwheels_own_fmu(fmu_dir, tmp_path, capsys):
    system = section_v_system()
    ssd = tmp_path / "SystemStructure.ssd"
    ssp.write_ssd(system, ssd, sources={c.name: f"elsewhere/{c.name}.fmu" for c in system.components})
    assert main(["run", str(ssd), "--t-end", "0.1", "--no-progress", "--fmu-dir", str(fmu_dir),
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "FMU source" in err and "elsewhere/KinematicCompensator.fmu" in err and "not found" in err


def test_a_url_source_is_refused(tmp_path):
    system = section_v_system()
    ssd = tmp_path / "SystemStructure.ssd"
    ssp.write_ssd(system, ssd, sources={c.name: f"https://example.org/{c.name}.fmu" for c in system.components})
    with pytest.raises(BadSystemError, match="is a URL"):
        read_system(ssd)


def test_an_ssp_with_two_system_structures_is_refused(tmp_path):
    path = tmp_path / "two.ssp"
    xml = ssp.system_to_xml(section_v_system(), ssp.connected_connectors(section_v_system()))
    with pytest.warns(UserWarning, match="Duplicate name"), zipfile.ZipFile(path, "w") as zf:
        zf.writestr("SystemStructure.ssd", xml)
        zf.writestr("SystemStructure.ssd", xml)
    with pytest.raises(BadSystemError, match="2 SystemStructure.ssd entries"):
        read_system(path)


def test_an_ssp_larger_than_the_cap_is_not_extracted(tmp_path, monkeypatch):
    monkeypatch.setattr(ssp, "MAX_SSP_BYTES", 1000)
    path = tmp_path / "big.ssp"
    xml = ssp.system_to_xml(section_v_system(), ssp.connected_connectors(section_v_system()))
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("SystemStructure.ssd", xml)
        zf.writestr("resources/zeros.bin", bytes(5000))
    with pytest.raises(BadSystemError, match="more than the limit of 1000 bytes"):
        read_system(path)
