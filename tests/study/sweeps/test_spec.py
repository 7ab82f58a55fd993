"""Sweep specs: parsing, the list of runs, each run's system; malformed specs; the table files.

No FMUs and no cluster here: these are the rules that make a SPEC mean one list of runs.
"""

import math

import pytest

from triwheel.components.configure import defaults
from triwheel.study.cli.main import main
from triwheel.study.errors import BadUsageError
from triwheel.study.sweeps.spec import builtin_specs, parse_spec, read_spec
from triwheel.study.sweeps.table import JOURNAL, Table, csv_text, read_csv, read_journal, resumed


def _spec(axes, sweep=None, fixed=None):
    doc = {"sweep": {"t_end": 1.0, **(sweep or {})}, "axes": axes}
    if fixed is not None:
        doc["fixed"] = fixed
    return parse_spec(doc)


def test_product_runs_in_file_order_first_axis_slowest():
    spec = _spec({"K_s": [5, 10], "KinematicCompensator.seed": {"range": {"start": 1, "stop": 3}}})
    # itertools.product order: the run index is the table's row order, so it is part of the contract
    assert [tuple(p.values.values()) for p in spec.points] == [
        (5.0, 1), (5.0, 2), (5.0, 3), (10.0, 1), (10.0, 2), (10.0, 3)]
    assert [p.index for p in spec.points] == list(range(6))
    assert isinstance(spec.points[0].values["K_s"], float)       # Real axis: ints from TOML become floats


def test_zip_and_groups():
    spec = _spec({"KinematicCompensator.seed": [1, 2, 3], "plant_mass_scale": [0.9, 1.0, 1.1]},
                 sweep={"combine": "zip"})
    # zip: the i-th run takes the i-th value of every axis
    assert [tuple(p.values.values()) for p in spec.points] == [(1, 0.9), (2, 1.0), (3, 1.1)]
    spec = _spec({"K_s": [5, 10], "KinematicCompensator.seed": [1, 2], "plant_mass_scale": [0.9, 1.1]},
                 sweep={"combine": [["K_s"], ["KinematicCompensator.seed", "plant_mass_scale"]]})
    # product over groups, zip within: 2 gains x 2 (seed, mass) pairs
    assert [tuple(p.values.values()) for p in spec.points] == [
        (5.0, 1, 0.9), (5.0, 2, 1.1), (10.0, 1, 0.9), (10.0, 2, 1.1)]


def test_ranges_include_a_stop_on_the_grid():
    spec = _spec({"DynamicController.K_s1": {"range": {"start": 0.1, "stop": 0.3, "step": 0.1}}})
    # 0.1 + 2 * 0.1 is 0.30000000000000004 in floating point: the stop must still be included
    assert [p.values["DynamicController.K_s1"] for p in spec.points] == [0.1, 0.2, 0.3]
    spec = _spec({"Lambda": {"range": {"start": 2.0, "stop": 4.0, "num": 3}}})
    assert [p.values["Lambda"] for p in spec.points] == [2.0, 3.0, 4.0]


def test_random_axes_are_reproducible_and_independent():
    axis = {"random": {"distribution": "uniform", "low": 0.7, "high": 1.3, "n": 50}}
    a = _spec({"plant_mass_scale": axis, "Gamma_scale": axis}, sweep={"combine": "zip", "seed": 3})
    b = _spec({"plant_mass_scale": axis, "Gamma_scale": axis}, sweep={"combine": "zip", "seed": 3})
    va = [p.values["plant_mass_scale"] for p in a.points]
    # same spec, same draws (bit for bit: the table must not depend on when it is parsed)
    assert va == [p.values["plant_mass_scale"] for p in b.points]
    assert all(0.7 <= v < 1.3 for v in va)
    # two axes without their own seed draw different streams
    assert va != [p.values["Gamma_scale"] for p in a.points]
    c = _spec({"plant_mass_scale": {"random": {**axis["random"], "seed": 9}}})
    assert [p.values["plant_mass_scale"] for p in c.points] != va
    ints = _spec({"KinematicCompensator.seed": {"random": {"distribution": "integers", "low": 0, "high": 5, "n": 20}}})
    assert {type(p.values["KinematicCompensator.seed"]) for p in ints.points} == {int}


def test_plant_mass_scale_touches_the_true_plant_only():
    spec = _spec({"plant_mass_scale": [1.25]})
    system = spec.system_for(spec.points[0])
    plant = system.component("Plant").parameters
    base = defaults("Plant")
    # the four masses scale (the inertias are computed from them inside the plant) ...
    assert {m: plant[m] for m in ("m_p", "m_p_edge", "m_w", "m_w_rim")} == pytest.approx(
        {m: 1.25 * base[m] for m in ("m_p", "m_p_edge", "m_w", "m_w_rim")}, rel=1e-15)
    # ... and the controller keeps its nominal Theta_hat(0): nothing else is bound
    assert system.component("DynamicController").parameters == {}
    assert system.stop_time == 1.0


def test_scales_compose_with_fixed_values():
    spec = _spec({"plant_m_p_scale": [2.0]}, fixed={"Plant.m_p": 30.0, "plant_mass_scale": 0.5})
    # fixed m_p = 30, times the common factor 0.5, times the axis' own factor 2
    assert spec.system_for(spec.points[0]).component("Plant").parameters["m_p"] == pytest.approx(30.0)
    assert spec.system_for(spec.points[0]).component("Plant").parameters["m_w"] == pytest.approx(
        0.5 * defaults("Plant")["m_w"])


def test_rate_axes_set_step_size_and_sample_period_together():
    spec = _spec({"compensator_rate_hz": [5, 2], "controller_rate_hz": [50]})
    s = spec.system_for(spec.points[1])
    comp, ctrl = s.component("KinematicCompensator"), s.component("DynamicController")
    # the components refuse a sample_period that differs from their communication step
    assert comp.step_size == comp.parameters["sample_period"] == 0.5
    assert ctrl.step_size == ctrl.parameters["sample_period"] == 0.02
    assert s.step_factors() == {"KinematicCompensator": 500, "DynamicController": 20, "Plant": 1}


def test_initial_heading_in_degrees():
    spec = _spec({"initial_heading_deg": [90]})
    assert spec.system_for(spec.points[0]).component("Plant").parameters["theta0"] == pytest.approx(math.pi / 2)


@pytest.mark.parametrize("axes,sweep,fixed,message", [
    ({"wheel_size": [1]}, {}, None, "axes.wheel_size: unknown axis 'wheel_size'"),
    ({"Plant.nope": [1]}, {}, None, "axes.Plant.nope: unknown axis 'Plant.nope': Plant has no parameter 'nope'"),
    ({"Nobody.x": [1]}, {}, None, "axes.Nobody.x: unknown axis 'Nobody.x': no component 'Nobody'"),
    ({"Plant.m_p": ["heavy"]}, {}, None, "axes.Plant.m_p[0]: 'heavy' is not a Real"),
    ({"KinematicCompensator.seed": [1.5]}, {}, None, "axes.KinematicCompensator.seed[0]: 1.5 is not an Integer value"),
    ({"KinematicCompensator.noise": [1]}, {}, None, "axes.KinematicCompensator.noise[0]: 1 is not a Boolean value"),
    ({"Plant.m_p": []}, {}, None, "axes.Plant.m_p: empty axis"),
    ({"Plant.m_p": {"range": {"start": 3, "stop": 1, "step": 1}}}, {}, None, "axes.Plant.m_p.range: empty axis"),
    ({"Plant.m_p": {"random": {"n": 0, "low": 1, "high": 2}}}, {}, None, "axes.Plant.m_p.random.n: 0 must be >= 1"),
    ({"Plant.m_p": {"random": {"n": 3, "low": 1, "high": 2, "sigma": 1}}}, {}, None,
     "axes.Plant.m_p.random.sigma: unknown key 'sigma'"),
    ({"KinematicCompensator.seed": {"random": {"n": 3, "low": 0, "high": 9}}}, {}, None,
     "axes.KinematicCompensator.seed.random.distribution: 'uniform' does not fit the Integer axis"),
    ({"Plant.m_p": {"values": [1], "range": {"start": 1, "stop": 2}}}, {}, None,
     "axes.Plant.m_p: give exactly one of values, range, random"),
    ({"Plant.m_p": 3}, {}, None, "axes.Plant.m_p: expected a list of values or a table"),
    ({"DynamicController.sample_period": [0.02]}, {}, None, "use 'controller_rate_hz'"),
    ({"compensator_rate_hz": [10, 3]}, {}, None, "axes.compensator_rate_hz[1]: 3.0 Hz gives a KinematicCompensator "
                                                 "step of 0.3333333333333333 s, not a whole multiple"),
    ({"K_s": [1], "DynamicController.K_s1": [2]}, {}, None, "'K_s' and 'DynamicController.K_s1' both set"),
    ({"K_s": [1, 2], "Lambda": [1]}, {"combine": "zip"}, None, "zipped axes differ in length: K_s (2), Lambda (1)"),
    ({"K_s": [1]}, {"combine": "spiral"}, None, "sweep.combine: 'spiral'"),
    ({"K_s": [1]}, {"t_end": "long"}, None, "sweep.t_end: 'long' is not a Real"),
    ({"K_s": [1]}, {"t_end": 0}, None, "sweep.t_end 0.0: must be > 0.0 s"),
    ({"K_s": [1]}, {"coupling": "gauss"}, None, "sweep.coupling: 'gauss' is not one of sampled, jacobi"),
    ({"K_s": [1]}, {"workers": 4}, None, "sweep.workers: unknown key 'workers'"),
    ({"K_s": [1]}, {}, {"Plant.mass": 3}, "fixed.Plant.mass: unknown axis 'Plant.mass'"),
    ({"K_s": [1]}, {}, {"K_s": 2}, "fixed.K_s: 'K_s' is also an axis"),
    ({}, {}, None, "axes: expected a table with at least one axis"),
    ({"Plant": {"m_p": [1.0]}}, {}, None, 'axes.Plant: quote dotted names: write "Plant.m_p" = ...'),
])
def test_malformed_specs_are_rejected_naming_the_key(axes, sweep, fixed, message):
    with pytest.raises(BadUsageError) as exc:
        _spec(axes, sweep, fixed)
    assert message in str(exc.value)


def test_malformed_spec_through_the_cli_exits_2_with_one_line(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text('[sweep]\nt_end = 1.0\n[axes]\n"DynamicController.K_s3" = [1.0]\n')
    code = main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2
    assert "axes.DynamicController.K_s3: unknown axis" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()          # rejected before anything ran or was written
    spec.write_text("[sweep\n")
    assert main(["sweep", str(spec), "--no-progress"]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert main(["sweep", "montecarlo", "--workers", "0", "--no-progress"]) == 2
    assert "--workers 0: must be a whole number >= 1" in capsys.readouterr().err
    for bad in ("0", "-5", "inf", "nan"):
        assert main(["sweep", "montecarlo", "--worker-timeout", bad, "--out", str(tmp_path / "w"),
                     "--no-progress"]) == 2
        assert f"--worker-timeout {float(bad):g}: must be a positive number of seconds" in capsys.readouterr().err
    assert not (tmp_path / "w").exists()
    assert main(["sweep", "nosuchspec", "--no-progress"]) == 2
    assert "spec file not found (shipped specs: montecarlo, rate_grid)" in capsys.readouterr().err


def test_shipped_specs_parse_and_are_what_the_docs_say():
    shipped = builtin_specs()
    assert set(shipped) >= {"montecarlo", "rate_grid"}
    mc = read_spec("montecarlo")
    # 40 runs: seeds 1..40 zipped with 40 plant-mass factors, noise on, the full 45 s
    assert len(mc.points) == 40 and mc.t_end == 45.0 and mc.fixed == {"KinematicCompensator.noise": True}
    assert [p.values["KinematicCompensator.seed"] for p in mc.points] == list(range(1, 41))
    assert all(0.7 <= p.values["plant_mass_scale"] <= 1.3 for p in mc.points)
    grid = read_spec("rate_grid")
    assert len(grid.points) == 48
    assert sorted({p.values["compensator_rate_hz"] for p in grid.points}) == [1.0, 2.0, 5.0, 10.0]


def test_table_is_sorted_by_run_whatever_the_completion_order(tmp_path):
    table = Table(tmp_path, {"digest": "d"})
    for i in (2, 0, 1):
        table.add({"run": i, "x": i * 0.1, "status": "ok", "error": None, "wall_time_s": 1.0, "run_dir": f"runs/{i}"})
    table.close()
    rows = read_csv(tmp_path / "sweep.csv")
    assert [r["run"] for r in rows] == ["0", "1", "2"]
    assert rows[1]["x"] == repr(0.1) and rows[2]["x"] == repr(0.2)      # repr: floats read back exactly
    assert list(rows[0]) == ["run", "x", "status", "error", "wall_time_s", "run_dir"]   # timing, then folder last
    # the journal keeps the completion order; a line cut short by a kill is skipped on resume
    with open(tmp_path / JOURNAL, "a") as f:
        f.write('{"row": {"run": 3, "x"')
    header, journalled = read_journal(tmp_path / JOURNAL)
    assert header == {"digest": "d"} and sorted(journalled) == [0, 1, 2]
    again = Table(tmp_path, {"digest": "d"}, resumed(tmp_path / JOURNAL, "d", runs=3))
    assert sorted(again.rows) == [0, 1, 2]
    again.close()
    with pytest.raises(BadUsageError, match="holds a different sweep"):
        resumed(tmp_path / JOURNAL, "other", runs=3)


@pytest.mark.parametrize("damage", [
    b'{"row": {"run": 7, "status": "ok"}}\n',              # an index the spec does not have
    b'{"row": {"run": -1, "status": "ok"}}\n',
    b'{"row": {"run": "1", "status": "ok"}}\n',            # an index that is not an integer
    b'{"row": {"run": true, "status": "ok"}}\n',
    b'{"row": {"run": 2}}\n',                               # no status
    b'{"row": [1, 2]}\n[]\n"text"\n3\nnull\n',            # JSON, but no journal entry
    b'\xff\xfe not UTF-8 \x80\n',
    b'[' * 100_000 + b'\n',                                  # nested past the parser's recursion limit
])
def test_resume_skips_damaged_journal_lines_and_keeps_the_good_rows(tmp_path, damage):
    table = Table(tmp_path, {"digest": "d"})
    table.add({"run": 0, "status": "ok", "error": None, "run_dir": "runs/0"})
    table.close()
    with open(tmp_path / JOURNAL, "ab") as f:
        f.write(damage)
    rows = resumed(tmp_path / JOURNAL, "d", runs=3)
    assert sorted(rows) == [0]                     # the damaged line's run is run again


def test_resume_refuses_a_journal_without_a_header(tmp_path):
    (tmp_path / JOURNAL).write_bytes(b'\x00' * 64)
    with pytest.raises(BadUsageError, match=r"holds a different sweep \(spec digest \?"):
        resumed(tmp_path / JOURNAL, "d", runs=3)


def test_csv_quotes_error_messages():
    import csv
    import io
    text = csv_text([{"run": 0, "status": "failed", "error": 'Plant: "x", y\nz'}])
    # an error message with a comma, quotes and a newline is still one CSV field, read back unchanged
    rows = list(csv.DictReader(io.StringIO(text)))
    assert len(rows) == 1 and rows[0]["error"] == 'Plant: "x", y\nz'


def test_parquet_holds_the_same_rows(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    from triwheel.study.sweeps.table import write_parquet
    rows = [{"run": 1, "a": 2, "status": "failed", "error": "boom"},
            {"run": 0, "a": 1.5, "status": "ok", "error": None}]
    table = pq.read_table(write_parquet(rows, tmp_path / "t.parquet")).to_pylist()
    # sorted by run; an int/float column becomes float; None stays null
    assert table == [{"run": 0, "a": 1.5, "status": "ok", "error": None}, {"run": 1, "a": 2.0, "status": "failed",
                                                                          "error": "boom"}]


@pytest.mark.parametrize("fixed, axes, warned", [
    ({}, {"KinematicCompensator.seed": {"values": [1, 2]}}, True),
    ({"KinematicCompensator.noise": False}, {"KinematicCompensator.seed": {"values": [1, 2]}}, True),
    ({"KinematicCompensator.noise": True}, {"KinematicCompensator.seed": {"values": [1, 2]}}, False),
    ({}, {"KinematicCompensator.seed": {"values": [1, 2]}, "KinematicCompensator.noise": {"values": [False, True]}},
     False),                                                       # noise on in some runs: the seed matters there
    ({}, {"plant_mass_scale": {"values": [0.9, 1.1]}}, False),     # no seed axis
])
def test_a_seed_axis_without_noise_is_warned_about(fixed, axes, warned):
    spec = parse_spec({"sweep": {"name": "s", "t_end": 1.0}, "fixed": fixed, "axes": axes})
    assert bool(spec.warnings()) is warned
    if warned:
        assert spec.warnings() == ['axis KinematicCompensator.seed has no effect: sensor noise is off in every run '
                                   '(add "KinematicCompensator.noise" = true under [fixed])']


def test_the_cli_warns_about_a_seed_axis_without_noise_in_a_dry_run(tmp_path, capsys):
    spec = tmp_path / "seeds.toml"
    spec.write_text('[sweep]\nt_end = 1.0\n[axes]\n"KinematicCompensator.seed" = { values = [1, 2] }\n')
    assert main(["sweep", str(spec), "--dry-run"]) == 0
    assert "warning: " + str(spec) + ": axis KinematicCompensator.seed has no effect" in capsys.readouterr().err
