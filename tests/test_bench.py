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
from pipeline.bench.runner import CASES, TARGETS, VIEWS, Target
from pipeline.cli import COMMANDS, command_named, main
from pipeline.errors import InputError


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
        "identify_chain",
        "road_estimate",
        "fleet",
    }
    assert {t.case for t in TARGETS} <= set(CASES) | set(VIEWS)
    assert set(VIEWS) == {"profile", "repro"}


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


# the profile view and the end-to-end floors ------------------------------------------------
ROOT = Path(__file__).resolve().parents[1]


def test_floor_graph_is_the_stage_graph_with_bare_python_starts():
    import yaml

    from pipeline.bench.case_end_to_end import FLOOR_COMMAND, floor_dvc_yaml

    real = yaml.safe_load((ROOT / "dvc.yaml").read_text())
    floor = yaml.safe_load(floor_dvc_yaml((ROOT / "dvc.yaml").read_text()))
    assert list(floor["stages"]) == list(real["stages"])
    for name, stage in real["stages"].items():
        other = floor["stages"][name]
        assert other["cmd"] == FLOOR_COMMAND
        assert other["deps"] == stage["deps"] and other.get("params") == stage.get("params")
        for key in ("outs", "metrics"):
            entries = stage.get(key, [])
            paths = [e if isinstance(e, str) else next(iter(e)) for e in entries]
            assert [next(iter(e)) for e in other.get(key, [])] == paths
            for entry, original in zip(other.get(key, []), entries, strict=True):
                options = next(iter(entry.values()))
                assert options["persist"] is True  # the real run's outputs are not deleted
                if isinstance(original, dict):  # cache: false and the like are kept
                    kept = {k: v for k, v in options.items() if k != "persist"}
                    was = {k: v for k, v in (next(iter(original.values())) or {}).items()}
                    was.pop("persist", None)
                    assert kept == was
    assert floor["plots"] == real["plots"]


def test_profile_runs_a_stage_in_its_own_process(tmp_path):
    from pipeline.bench import profile
    from pipeline.io.workspace import copy_repository

    work = copy_repository(ROOT, tmp_path / "repo", commit=False)
    row = profile.profile_stage(work, "calibrate", "*")
    assert row["stage"] == "calibrate" and row["drive"] == "*"
    assert 0 < row["import_s"] < row["startup_s"] < row["wall_s"]
    assert row["run_s"] > 0 and 0 < row["startup_cpu_s"] < row["cpu_s"]
    assert 20 < row["peak_rss_mb"] < 4096
    assert row["startup_s"] == pytest.approx(row["wall_s"] - row["run_s"])
    assert (work / "processed" / "calibration" / "fits.parquet").is_file()
    rows = [row, {**row, "wall_s": 1.0, "peak_rss_mb": 1e4}]
    totals = profile.totals(rows)
    assert totals["calibrate"]["wall_s"] == pytest.approx(row["wall_s"] + 1.0)
    assert totals["calibrate"]["peak_rss_mb"] == 1e4
    lines = profile.table(rows)
    assert len(lines) == 3 and lines[0].split()[:2] == ["stage", "drive"]
    assert lines[1].split()[:2] == ["calibrate", "*"]


def test_read_raw_reads_every_channel_of_an_mdf4_drive(tmp_path):
    import yaml
    from asammdf import MDF, Signal

    from pipeline.bench.case_end_to_end import read_raw

    folder = tmp_path / "raw" / "drives" / "d"
    folder.mkdir(parents=True)
    t = np.arange(0.0, 2.0, 0.001)
    mdf = MDF(version="4.10")
    mdf.append([Signal(np.sin(t), t, name=f"{w}_V", unit="V") for w in "ABCD"], comment="s")
    mdf.append([Signal(t[::20] * 3.6, t[::20], name="v", unit="km/h")], comment="speed")
    mdf.save(folder / "drive.mf4")
    mdf.close()
    (folder / "road.csv").write_text("distance_m,l,r\n0,0,0\n1,0,0\n")
    meta = {"strain": {"file": "drive.mf4"}, "speed": {"file": "drive.mf4"}}
    meta["road"] = {"file": "road.csv"}
    (folder / "drive.yaml").write_text(yaml.safe_dump(meta))
    read = read_raw(tmp_path, "d")
    assert read["read_s"] > 0 and read["read_peak_rss_bytes"] > 0
    # every channel of both groups (masters included) and the survey table
    assert read["read_arrays"] == 5 + 2 + 1


def test_stages_that_only_read_calibrations_do_not_import_statsmodels():
    # loads and report invert recorded fits: statsmodels (OLS) is for fitting sessions only
    probe = (
        "import sys\n"
        "import pipeline.stages.loads\n"
        "print('statsmodels' in sys.modules, 'scipy.stats' in sys.modules)\n"
        "import pipeline.calibration.fit\n"
        "print('statsmodels' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["False", "False", "False"]


def test_repro_view_is_the_ratio_of_the_two_timed_graphs(tmp_path, monkeypatch):
    """``bench repro`` times end_to_end's repro and floor graphs in one copy (incremental off)
    and judges their ratio against the end-to-end goal."""
    import yaml

    from pipeline.bench import case_end_to_end, case_repro, runner

    root = tmp_path / "root"
    root.mkdir()
    (root / "dvc.yaml").write_text("stages: {}\n")
    (root / "params.yaml").write_text(yaml.safe_dump({"drives": ["d1", "d2"]}))
    seen = []

    def fake_repro(work, repeats):
        seen.append(("repro", repeats, yaml.safe_load((work / "params.yaml").read_text())))
        return {"sample_repro_s": 30.0, "sample_repro_cpu_s": 50.0, "repro_load_average": [1.0]}

    def fake_floor(work, repeats):
        seen.append(("floor", repeats, work))
        return {"dvc_floor_s": 10.0, "dvc_floor_cpu_s": 5.0, "dvc_floor_load_average": [1.0]}

    monkeypatch.setattr(case_end_to_end, "_repro", fake_repro)
    monkeypatch.setattr(case_end_to_end, "_floor", fake_floor)
    result = case_repro.run(repeats=3, root=root)
    assert result["repro_floor_ratio"] == pytest.approx(3.0)
    assert result["repro_floor_cpu_ratio"] == pytest.approx(10.0)
    assert result["sample_drives"] == ["d1", "d2"] and result["repeats"] == 2
    assert [s[:2] for s in seen] == [("repro", 2), ("floor", 2)]
    assert seen[0][2]["fleet"]["incremental"] is False
    assert not (root / "processed").exists()  # the copy ran, not the root
    (target,) = [t for t in runner.TARGETS if t.case == "repro"]
    assert target.check(result)["met"] is True
    assert target.check({**result, "repro_floor_ratio": 17.7})["met"] is False
    assert case_repro.run(quick=True, root=root)["repeats"] == 1
    with pytest.raises(InputError):
        case_repro.run(root=tmp_path / "none")


def test_repro_and_floor_report_wall_and_cpu_medians(tmp_path, monkeypatch):
    from pipeline.bench import case_end_to_end

    (tmp_path / "dvc.yaml").write_text(
        "stages:\n  a:\n    cmd: python -m pipeline stage a\n    outs:\n    - out\n"
    )
    (tmp_path / "dvc.lock").write_text("schema: '2.0'\n")
    runs = iter(range(10))

    def fake_measure(command, cwd):
        k = next(runs)
        assert "python -c pass" in (cwd / "dvc.yaml").read_text() or k < 3
        return {"wall_s": 10.0 + k, "user_s": 2.0 * k, "system_s": 1.0, "peak_rss_bytes": 1}

    monkeypatch.setattr(case_end_to_end, "measure", fake_measure)
    repro = case_end_to_end._repro(tmp_path, 2)  # runs 0 (untimed), 1, 2
    assert repro["repro_f_s_all"] == [11.0, 12.0] and repro["sample_repro_s"] == 11.5
    assert repro["repro_f_cpu_s_all"] == [3.0, 5.0] and repro["sample_repro_cpu_s"] == 4.0
    floor = case_end_to_end._floor(tmp_path, 2)  # runs 3 (untimed), 4, 5
    assert floor["dvc_floor_s_all"] == [14.0, 15.0] and floor["dvc_floor_cpu_s"] == 10.0
    assert "python -m pipeline stage a" in (tmp_path / "dvc.yaml").read_text()  # restored
