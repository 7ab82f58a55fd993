"""One validation for every command: what run refuses, validate and export refuse too, with the
same message, before anything is written (algebraic loops, units, component names, empty values)."""

import re
from dataclasses import replace

import pytest

from triwheel.core import Component, Connection, System
from triwheel.core.errors import BadSystemError
from triwheel.core.ssp import write_ssd
from triwheel.study.cli.main import main
from triwheel.study.section_v.scenario import section_v_system, with_built_fmus

pytestmark = pytest.mark.fmu


def _loop(tmp_path, fmu_dir):
    """Section V with a second compensator K2 whose heading output feeds the first one's heading
    input and back: both outputs depend directly on those inputs (their ModelStructure says so)."""
    system = with_built_fmus(section_v_system(), fmu_dir)
    k1 = system.component("KinematicCompensator")
    conns = tuple(c for c in system.connections if (c.end_component, c.end_variable) != (k1.name, "theta"))
    conns += (Connection(k1.name, "y_c2", "K2", "theta"), Connection("K2", "y_c2", k1.name, "theta"),
              Connection("Plant", "x_r", "K2", "x_r"), Connection("Plant", "y_r", "K2", "y_r"))
    system = replace(system, components=system.components + (replace(k1, name="K2"),), connections=conns)
    return write_ssd(system, tmp_path / "loop.ssd", sources={c.name: c.source for c in system.components})


def _refused_everywhere(ssd, tmp_path, capsys, expected, extra=()):
    """run, validate and export all exit 2 with ``expected`` on stderr and write nothing."""
    for command in (["run", str(ssd), "--out", str(tmp_path / "run")],
                    ["validate", str(ssd)],
                    ["export", str(ssd), "--out", str(tmp_path / "export")]):
        assert main([*command, *extra]) == 2, command
        err = capsys.readouterr().err
        assert expected in err and "Traceback" not in err, (command, err)
    assert not (tmp_path / "run").exists() and not (tmp_path / "export").exists()


def test_an_algebraic_loop_is_refused_by_every_command_and_valid_for_jacobi(fmu_dir, tmp_path, capsys):
    ssd = _loop(tmp_path, fmu_dir)
    _refused_everywhere(ssd, tmp_path, capsys, "algebraic loop: KinematicCompensator -> K2 -> KinematicCompensator")
    assert main(["validate", str(ssd), "--coupling", "jacobi"]) == 0
    assert "valid (4 components, 19 connections)" in capsys.readouterr().out
    assert main(["run", str(ssd), "--coupling", "jacobi", "--t-end", "0.2", "--out", str(tmp_path / "jacobi"),
                 "-q"]) == 0


@pytest.mark.parametrize("start, end", [
    (("Plant", "theta"), ("KinematicCompensator", "x_r")),       # rad into m
    (("Plant", "x_r"), ("DynamicController", "phi")),            # m into rad
    (("Plant", "u1"), ("KinematicCompensator", "y_r")),          # rad/s into m
])
def test_a_connection_between_different_units_is_refused(fmu_dir, tmp_path, capsys, start, end):
    system = with_built_fmus(section_v_system(), fmu_dir)
    conns = tuple(c for c in system.connections if (c.end_component, c.end_variable) != end)
    system = replace(system, connections=conns + (Connection(*start, *end),))
    ssd = write_ssd(system, tmp_path / "units.ssd", sources={c.name: c.source for c in system.components})
    _refused_everywhere(ssd, tmp_path, capsys, f"connection {start[0]}.{start[1]} -> {end[0]}.{end[1]}: "
                                               f"{start[0]}.{start[1]} is in ")


def test_an_ssd_connector_unit_that_is_not_the_fmus_is_refused(fmu_dir, tmp_path, capsys):
    system = with_built_fmus(section_v_system(), fmu_dir)
    ssd = write_ssd(system, tmp_path / "units.ssd", sources={c.name: c.source for c in system.components})
    text = re.sub(r'(<ssd:Connector name="x_r" kind="output">\s*<ssc:Real)', r'\1 unit="rad"', ssd.read_text(), count=1)
    assert 'unit="rad"' in text
    ssd.write_text(text)
    _refused_everywhere(ssd, tmp_path, capsys, "component Plant: connector 'x_r' is in rad but Plant.fmu declares m")


def test_ssd_connectors_of_different_units_are_refused(fmu_dir, tmp_path, capsys):
    system = with_built_fmus(section_v_system(), fmu_dir)
    ssd = write_ssd(system, tmp_path / "units.ssd", sources={c.name: c.source for c in system.components})
    text = ssd.read_text()
    for kind in ("input", "output"):        # both ends of Plant.x_r -> KinematicCompensator.x_r, in other units
        text = re.sub(rf'(<ssd:Connector name="x_r" kind="{kind}">\s*<ssc:Real)', rf'\1 unit="{kind}"', text, count=1)
    ssd.write_text(text)
    _refused_everywhere(ssd, tmp_path, capsys,
                        "connection Plant.x_r -> KinematicCompensator.x_r: unit mismatch (output -> input)")


@pytest.mark.parametrize("name", ["a,b", "a.b", "a b", "a=b", 'a"b', "", "-a", "a\nb"])
def test_a_component_name_that_would_break_the_results_is_refused(name):
    comp = Component(name, "x.fmu", "Fault", 0.01, {})
    with pytest.raises(BadSystemError, match=r"component name .*: expected letters, digits, '_' or '-'"):
        System("s", (comp,), (), 0.01)


def test_a_component_name_with_a_comma_in_an_ssd_is_a_clear_error(fmu_dir, tmp_path, capsys):
    ssd = _loop(tmp_path, fmu_dir)
    ssd.write_text(ssd.read_text().replace('"K2"', '"K,2"'))
    assert main(["validate", str(ssd)]) == 2
    err = capsys.readouterr().err
    assert "component name 'K,2': expected letters" in err and "Traceback" not in err


@pytest.mark.parametrize("option", [["--set", "Plant.a="], ["--set", "KinematicCompensator.rule_file="],
                                    ["--set", "KinematicCompensator.waypoints=  "]])
def test_an_empty_value_is_refused_not_taken_as_the_default(fmu_dir, tmp_path, capsys, option):
    assert main(["run", "--fmu-dir", str(fmu_dir), "--t-end", "0.1", "--out", str(tmp_path / "r"), *option]) == 2
    err = capsys.readouterr().err
    assert f"--set {option[1]!r}: no value (an empty value is not the default" in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("command", [["sweep", "montecarlo", "--dry-run"], ["report", "--dry-run"]])
def test_an_empty_scheduler_address_is_refused(command, capsys):
    assert main([*command, "--scheduler", ""]) == 2
    assert "argument --scheduler: expected a value, got an empty one" in capsys.readouterr().err
