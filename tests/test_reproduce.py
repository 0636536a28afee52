"""`homatt reproduce` end to end on a short run (the 8 seeds of the default, 6 s instead of 10): every
artefact is written, and every number of Table 1 -- which depend on the first 4 s alone -- is the
one docs/results and the README print."""

import json
from pathlib import Path

import pytest

from homatt.cli import main


@pytest.fixture(scope="module")
def outdir(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    assert main(["reproduce", "--out", str(out), "--seeds", "8", "--t-final", "6", "--quiet"]) == 0
    return out


def test_artefacts_written(outdir):
    for name in ("table1.md", "table1.csv", "claims.md", "summary.json"):
        assert (outdir / name).stat().st_size > 0
    for stem in ("fig1", "fig2", "fig3"):
        for ext in ("png", "pdf"):
            assert (outdir / f"{stem}.{ext}").stat().st_size > 1000


def _assert_close(a, b, path):
    """Same keys, lengths, strings and booleans; floats within 1e-12 relative (see the callers)."""
    if isinstance(b, dict):
        assert set(a) == set(b), (path, set(a) ^ set(b))
        for k in b:
            _assert_close(a[k], b[k], f"{path}/{k}")
    elif isinstance(b, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_close(x, y, f"{path}[{i}]")
    elif isinstance(b, float) and not isinstance(a, bool):
        assert a == pytest.approx(b, rel=1e-12, abs=0.0), (path, a, b)
    else:
        assert a == b, (path, a, b)


def test_summary_content(outdir):
    s = json.loads((outdir / "summary.json").read_text())
    for case in ("case1", "case2_acceleration", "case2_torque"):
        assert set(s["energy"][case]) == {"u_hom", "u_1", "u_2", "u_fxt", "lee"}
    assert s["rho"] == pytest.approx(0.421568, abs=1e-6)
    assert s["settling_time_bound"] == pytest.approx(9.8244, abs=1e-3)
    # Case 1 is deterministic and its numbers do not depend on the horizon beyond 4 s: the README's
    # and docs/results' values, at the precision they are printed
    assert s["jumps"]["case1"] == {"u_hom": [0.044], "u_1": [0.044], "u_2": [0.06], "u_fxt": [], "lee": [0.04]}
    printed = {"u_hom": 0.1044, "u_1": 0.1298, "u_2": 0.1522, "u_fxt": 0.2817, "lee": 0.0990}
    for n, v in printed.items():
        assert abs(s["energy"]["case1"][n] - v) <= 5e-5, n
    # Case 2 (means of the 8 seeds), both readings of delta_2, as docs/results/table1.md prints them
    printed2 = {"case2_acceleration": {"u_hom": 0.1156, "u_1": 0.1487, "u_2": 0.1511, "u_fxt": 0.2876, "lee": 0.1010},
                "case2_torque": {"u_hom": 0.1448, "u_1": 0.2007, "u_2": 0.1902, "u_fxt": 0.3564, "lee": 0.2069}}
    spread = {"case2_acceleration": {"u_hom": 0.0007, "u_2": 0.0036}, "case2_torque": {"u_hom": 0.0005, "u_2": 0.0034}}
    for case, values in printed2.items():
        for n, v in values.items():
            assert abs(s["energy"][case][n] - v) <= 5e-5, (case, n)
        for n, v in spread[case].items():
            assert abs(s["energy_std"][case][n] - v) <= 5e-5, (case, n)
    # and the committed summary (the full 10 s run) is what this code computes: every number this 6 s
    # run shares with it within 1e-12 relative (a change of the solvers' last bits, e.g. their warm
    # start, is allowed; a changed formula is not)
    committed = json.loads((Path(__file__).parents[1] / "docs" / "results" / "summary.json").read_text())
    for key in ("energy", "energy_std", "jumps", "jump_details_case1", "homogeneous_norm_xi0", "rho",
                "settling_time_bound"):
        _assert_close(s[key], committed[key], "/" + key)
    assert s["time_below"]["0.001"] == pytest.approx({"u_hom": 1.914, "u_1": 2.247, "u_2": 3.232, "u_fxt": 1.307,
                                                      "lee": 4.229}, abs=1e-9)
    assert s["time_below"]["1e-06"] == pytest.approx({"u_hom": 1.992, "u_1": 2.401, "u_2": None, "u_fxt": 1.389,
                                                      "lee": None}, abs=1e-9)
    jump = next(c for c in s["claims"] if c["id"] == "case1_norm_decays_across_jump")["measured"][0]
    assert (round(jump["norm_before"], 3), round(jump["norm_after"], 3)) == (2.535, 2.349)
    verdicts = {c["id"]: c["holds"] for c in s["claims"]}
    assert all(v for k, v in verdicts.items() if k.startswith("case1_")) and len(verdicts) == 10
    assert {"integrator", "control_period", "controller_sampling", "energy_quadrature", "seeds"} <= set(s["settings"])
    ids = {c["id"] for c in s["claims"]}
    assert "case1_u_hom_faster_than_u1_1e-06" in ids and "case2_torque_u_hom_least_energy" in ids
    # Case 1 energies against the paper's Table 1: +0.4 %, -3.2 %, -0.5 % (README)
    for n, diff in (("u_hom", 0.004), ("u_1", -0.032), ("u_2", -0.005)):
        paper = s["paper_energy"]["case1"][n]
        assert abs((s["energy"]["case1"][n] - paper) / paper - diff) < 0.0005, n
    claims = (outdir / "claims.md").read_text()
    assert "holds" in claims


def test_reproduce_rejects_bad_arguments(capsys):
    assert main(["reproduce", "--seeds", "0", "--quiet"]) == 2
    assert "seeds" in capsys.readouterr().err


def test_saturation_block(outdir):
    s = json.loads((outdir / "summary.json").read_text())["saturation"]
    assert s["bound"] == 0.5
    peak = s["max_abs_torque"]["case1"]
    # u_hom, u_1 and u_2 respect the paper's bound; u_fxt's outer degree does not
    for n in ("u_hom", "u_1", "u_2"):
        assert max(peak[n]) < 0.5 and not s["exceeds_bound"]["case1"][n]
    assert max(peak["u_fxt"]) > 0.5 and s["exceeds_bound"]["case1"]["u_fxt"]
    # where the bound never acts, the saturated rerun is the same run
    e = json.loads((outdir / "summary.json").read_text())["energy"]["case1"]
    assert abs(s["energy_saturated"]["case1"]["u_hom"] - e["u_hom"]) < 1e-12
    assert s["finite_time_survives"]["u_fxt"] and s["finite_time_survives"]["u_hom"]
    # the saturated rerun's u_fxt (README): E 0.2313, |xi| < 1e-6 at 1.463 s, peak 1.282 N m unsaturated
    assert abs(s["energy_saturated"]["case1"]["u_fxt"] - 0.2313) <= 5e-5
    assert s["time_below_saturated"]["1e-06"]["u_fxt"] == pytest.approx(1.463, abs=1e-9)
    assert round(max(peak["u_fxt"]), 3) == 1.282
    table = (outdir / "table1.md").read_text()
    assert "Torque: the paper's bound" in table and "u_fxt in Case 1" in table
