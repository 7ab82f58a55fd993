"""The numbers docs/coupling.md quotes are those of the runs it describes (in process: the same
bits as through the FMUs)."""

import re
from pathlib import Path

import pytest

from triwheel.study.section_v.run import run_system
from triwheel.study.section_v.scenario import section_v_system

from .quoted import cm

DOC = Path(__file__).resolve().parents[2] / "docs" / "coupling.md"


@pytest.fixture(scope="module")
def quoted():
    text = " ".join(DOC.read_text().split())
    diverges = re.search(r"With the paper's gains the run diverges at ([\d.]+) s", text)
    soft = re.search(r"K_s2=5` \(18 ms\) it tracks: final position error ([\d.]+) cm, RMS over the second half "
                     r"([\d.]+) cm \(sampled, the paper's gains: ([\d.]+) cm and ([\d.]+) cm\)", text)
    assert diverges and soft
    return float(diverges.group(1)), [float(g) for g in soft.groups()]


def test_the_jacobi_numbers(quoted, section_v_clean, tmp_path):
    diverges_at, (final, rms, sampled_final, sampled_rms) = quoted
    stiff = run_system(section_v_system(), None, coupling="jacobi", in_process=True, figures=False).summary
    assert stiff["status"] == "failed" and stiff["t_reached_s"] == diverges_at
    soft = run_system(section_v_system().with_parameters({"DynamicController": {"K_s2": 5.0}}), None,
                      coupling="jacobi", in_process=True, figures=False).summary
    assert (final, rms) == (cm(soft["position_error_final_m"]), cm(soft["position_error_rms_second_half_m"]))
    clean = section_v_clean.summary
    assert (sampled_final, sampled_rms) == (cm(clean["position_error_final_m"]),
                                            cm(clean["position_error_rms_second_half_m"]))
