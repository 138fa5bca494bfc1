"""The command line: readable tables, the JSON contract, exit codes and one-line errors."""

import json
import subprocess
import sys

import pytest

from linkwear.cli import main

OPTIMISED = "b=40.5 c=48.3 d=38.2 e=39.7 f=45.6 g=29.4 h=49.5 i=58.5 j=57.6 k=56.4".split()


def run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_evaluate_json_contract(capsys):
    code, out, _ = run(capsys, "evaluate", "jansen", "--assembly", "paper", "--json")
    assert code == 0
    record = json.loads(out)
    for key in (
        "mechanism",
        "assembly",
        "angles",
        "assembles",
        "lengths_mm",
        "gait",
        "pins",
        "wear_total_mean_m3",
        "wear_total_exact_m3",
        "crank_torque_peak_Nm",
        "crank_torque_cycle_integral_Nm_rad",
        "energy_check_max_rel_diff",
        "cond_max",
    ):
        assert key in record, key
    assert set(record["gait"]) == {"duty", "step_mm", "clearance_mm", "flatness", "ripple"}
    assert [p["name"] for p in record["pins"]][6] == "G (c-ground)"
    for pin in record["pins"]:
        for key in ("name", "rotation_rad", "mean_force_N", "peak_force_N", "wear_mean_m3", "wear_exact_m3"):
            assert key in pin
    assert abs(record["wear_total_mean_m3"] - 35.48e-15) < 0.003 * 35.48e-15
    assert record["angles"] == 361 and record["assembles"] is True


def test_evaluate_tables(capsys):
    code, out, _ = run(capsys, "evaluate", "--assembly", "paper")
    assert code == 0
    for fragment in ("Gait", "duty", "G (c-ground)", "wear exact", "Checks", "energy-method", "cond"):
        assert fragment in out


def test_set_and_options(capsys):
    code, out, _ = run(
        capsys,
        "evaluate",
        "--assembly",
        "paper",
        "--set",
        *OPTIMISED,
        "--json",
        "--speed",
        "2",
        "--load",
        "40",
        "--angles",
        "181",
    )
    record = json.loads(out)
    assert code == 0 and record["angles"] == 181 and record["lengths_mm"]["c"] == 48.3
    assert record["settings"]["speed_rev_s"] == 2.0 and record["settings"]["load_N"] == 40.0


def test_not_assembling_exits_1_and_says_where(capsys):
    code, out, err = run(capsys, "evaluate", "--set", *OPTIMISED)
    assert code == 1
    assert "DOES NOT ASSEMBLE" in out and "J5" in out and "deg" in out
    code, out, _ = run(capsys, "evaluate", "--set", *OPTIMISED, "--json")
    record = json.loads(out)
    assert code == 1 and record["assembles"] is False
    assert record["failure"]["step"] == "J5" and record["failure"]["angles_deg"]
    assert "NaN" not in out


@pytest.mark.parametrize(
    "args,fragments",
    [
        (["evaluate", "klonk"], ["Unknown mechanism 'klonk'"]),
        (["evaluate", "--assembly", "upside"], ["assembly mode 'upside'"]),
        (["evaluate", "--set", "z=3"], ["Unknown link 'z'"]),
        (["evaluate", "--set", "b=-3"], ["link 'b'", "-3"]),
        (["evaluate", "--set", "b=nan"], ["link 'b'", "nan"]),
        (["evaluate", "--set", "b=inf"], ["link 'b'", "inf"]),
        (["evaluate", "--set", "b=abc"], ["link 'b'", "abc"]),
        (["evaluate", "--set", "b"], ["NAME=MM", "'b'"]),
        (["evaluate", "--angles", "3"], ["angles", "3"]),
        (["evaluate", "--speed", "0"], ["--speed", "0"]),
        (["evaluate", "--load", "-1"], ["load", "-1"]),
        (["evaluate", "--bogus"], ["--bogus"]),
        (["frobnicate"], ["frobnicate"]),
    ],
)
def test_bad_input_one_line_exit_2(capsys, args, fragments):
    code, out, err = run(capsys, *args)
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, err


def test_malformed_file_via_cli(capsys, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("name = 'x'\n[lengths_mm]\na = 1.0\n")
    code, _, err = run(capsys, "evaluate", str(path))
    assert code == 2 and "bad.toml" in err and "ground" in err and err.count("\n") == 1


def test_mechanisms_lists_builtins(capsys):
    code, out, _ = run(capsys, "mechanisms", "--json")
    rows = json.loads(out)
    jansen = next(r for r in rows if r["name"] == "jansen")
    assert code == 0 and set(jansen["assemblies"]) == {"strandbeest", "paper"}
    assert jansen["lengths_mm"]["k"] == 61.9


def test_console_script_runs_without_traceback():
    proc = subprocess.run(
        [sys.executable, "-m", "linkwear.cli", "evaluate", "--set", "b=-1"], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "link 'b'" in proc.stderr


def test_workers_and_scheduler_together_are_rejected(capsys):
    code, _, err = run(capsys, "optimize", "--quick", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1")
    assert code == 2 and "--workers" in err and "--scheduler" in err and err.count("\n") == 1
