"""The benchmark command and its helpers: JSON schema, targets, measurement, lazy start-up.

Speed is never asserted here; the benchmark itself reports it against its targets.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipeline.bench.case_end_to_end import measure, scaling_exponent, stage_times
from pipeline.bench.runner import CASES, TARGETS, Target
from pipeline.cli import COMMANDS, command_named, main


@pytest.fixture(scope="module")
def quick_bench(tmp_path_factory) -> tuple[int, dict, Path]:
    root = tmp_path_factory.mktemp("bench")
    code = main(["--root", str(root), "bench", "iri", "kalman", "--quick", "--repeats", "1"])
    return code, json.loads((root / "reports" / "bench.json").read_text()), root


def test_quick_bench_writes_the_schema(quick_bench):
    code, payload, _ = quick_bench
    assert code == 0
    assert payload["quick"] is True and payload["repeats"] == 1 and payload["complete"] is True
    machine = payload["machine"]
    assert machine["cpu_count"] >= 1 and machine["python"].count(".") == 2
    assert machine["numpy"] == np.__version__
    assert set(machine["thread_env"]) == {
        "OPENBLAS_NUM_THREADS",
        "OMP_NUM_THREADS",
        "MKL_NUM_THREADS",
    }
    assert list(payload["cases"]) == ["iri", "kalman"]
    for case in payload["cases"].values():
        assert case["status"] == "ok", case
        assert case["ours_s"] > 0 and case["baseline_s"] > 0
        assert case["ratio"] == pytest.approx(case["baseline_s"] / case["ours_s"], rel=1e-12)
        assert case["n_samples"] > 0
    # the vectorised IRI and the loop run the same algorithm on the same profile
    assert payload["cases"]["iri"]["max_abs_diff"] < 1e-9


def test_quick_bench_judges_each_target_of_the_cases_run(quick_bench):
    _, payload, _ = quick_bench
    judged = {(t["case"], t["key"]): t for t in payload["targets"]}
    assert set(judged) == {(t.case, t.key) for t in TARGETS if t.case in ("iri", "kalman")}
    iri = judged[("iri", "ratio")]
    assert iri["measured"] == payload["cases"]["iri"]["ratio"]
    assert iri["met"] is (iri["measured"] >= 20.0)


def test_unknown_case_and_bad_repeats_are_user_errors(tmp_path, capsys):
    assert main(["--root", str(tmp_path), "bench", "nosuch"]) == 2
    assert "nosuch" in capsys.readouterr().err
    assert main(["--root", str(tmp_path), "bench", "iri", "--repeats", "0"]) == 2
    assert not (tmp_path / "reports" / "bench.json").exists()


def test_cases_of_the_command_are_the_runners():
    assert set(CASES) == {
        "iri",
        "vehicle",
        "kalman",
        "end_to_end",
        "identify",
        "road_estimate",
        "fleet",
    }
    assert {t.case for t in TARGETS} <= set(CASES)


def test_target_check_compares_and_leaves_unmeasured_open():
    target = Target("x", "ratio", ">=", 20.0, "")
    assert target.check({"ratio": 20.0})["met"] is True
    assert target.check({"ratio": 19.99})["met"] is False
    assert target.check({"ratio": None})["met"] is None
    assert target.check({})["met"] is None
    assert target.check({"ratio": True})["met"] is None
    assert Target("x", "s", "<=", 60.0, "").check({"s": 61.0})["met"] is False


def test_scaling_exponent_recovers_a_power_law():
    sizes = np.array([1.0, 4.0, 16.0])
    assert scaling_exponent(sizes, 3.0 * sizes**1.05) == pytest.approx(1.05, abs=1e-12)
    assert scaling_exponent(sizes * 1e4, 0.5 * sizes**0.5) == pytest.approx(0.5, abs=1e-12)


def test_stage_times_reads_the_run_output():
    text = "ingest       0.57 s\ncalibrate    0.13 s\nreport: x/index.html\nsmooth 12.00 s\n"
    assert stage_times(text) == {"ingest": 0.57, "calibrate": 0.13, "smooth": 12.0}


def test_measure_reports_a_childs_peak_memory_and_failures(tmp_path):
    # the child writes 300 MB, so its peak resident set is at least that
    allocate = "b = b'x' * 300_000_000; print(len(b))"
    result = measure([sys.executable, "-c", allocate], tmp_path)
    assert result["stdout"].strip() == "300000000"
    assert result["peak_rss_bytes"] >= 300_000_000
    assert result["wall_s"] > 0
    small = measure([sys.executable, "-c", "pass"], tmp_path)
    assert small["peak_rss_bytes"] < 300_000_000
    with pytest.raises(RuntimeError, match="exited with 3"):
        measure([sys.executable, "-c", "import sys; sys.exit(3)"], tmp_path)


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["stage", "ingest"], "stage"),
        (["--root", "x", "iri", "f.csv"], "iri"),
        (["--root=x", "bench", "--quick"], "bench"),
        (["--help"], None),
        (["--version"], None),
        (["nosuch"], None),
        ([], None),
    ],
)
def test_command_named(argv, expected):
    assert command_named(argv) == expected


def test_a_stage_imports_only_its_command_module():
    probe = (
        "import sys\n"
        "from pipeline.cli import main\n"
        "try:\n"
        "    main(['stage', '--help'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "print(sorted(m for m in sys.modules if m.startswith('pipeline.commands.')))\n"
        "print('matplotlib' in sys.modules, 'statsmodels' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    modules, heavy = done.stdout.strip().splitlines()[-2:]
    assert modules == "['pipeline.commands.stage']"
    assert heavy == "False False"
    assert "stage" in COMMANDS
