"""Fleet runs: serial, local processes and dask give byte-identical outputs; unchanged drives
are skipped; a worker killed mid-write is retried once, then reported, with nothing partial
left behind."""

from __future__ import annotations

import dataclasses
import hashlib
import os
import shutil
import subprocess
import sys
import urllib.request
from pathlib import Path

import pytest
import yaml

from pipeline.config import load_config
from pipeline.fleet import incremental, remote
from pipeline.fleet.executor import DriveTask, Store, run_stage, run_tasks
from pipeline.fleet.synthetic import write_synthetic_fleet
from pipeline.io.raw_writer import write_raw_drive
from pipeline.io.vehicle import read_vehicle
from pipeline.paths import Paths
from pipeline.registry import PER_DRIVE_STAGES
from pipeline.synth.drive import synthesize_drive
from pipeline.synth.fleet import fleet_specs

ROOT = Path(__file__).resolve().parents[1]
#: On PYTHONPATH with FLEET_TEST_FAULT set, its sitecustomize.py makes a worker process die
#: halfway through a stage's write (fresh worker interpreters import it; see its docstring).
FAULT_DIR = Path(__file__).resolve().parent / "fleet_fault"
FAULT_ENV = "FLEET_TEST_FAULT"
SECTION_M = 150.0  # the synthetic speed plan's length per speed
ANALYSIS_SECTION_M = 50.0  # short enough for steady sections at 40, 60 and 80 km/h
N_DRIVES = 3


def _params(root: Path, drives: list[str]) -> None:
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    params["drives"] = drives
    params["segmentation"]["section_length_m"] = ANALYSIS_SECTION_M
    params["simulation"] = {"models": ["quarter_car"], "tyre_models": ["point"]}
    params["comparison"]["reference_model"] = "quarter_car"
    params["fleet"] = {"workers": 1, "incremental": True, "retries": 1}
    (root / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))


def _hashes(root: Path) -> dict[str, str]:
    return {
        p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for folder in ("processed", "reports")
        for p in sorted((root / folder).rglob("*"))
        if p.is_file()
    }


def _mtimes(root: Path) -> dict[str, int]:
    """Modification times of the per-drive outputs (calibrate refits every gauge each run)."""
    return {
        p.relative_to(root).as_posix(): p.stat().st_mtime_ns
        for p in (root / "processed").rglob("*")
        if p.is_file() and p.parent.name != "calibration"
    }


def _copy(source: Path, target: Path, with_outputs: bool) -> Path:
    ignore = None if with_outputs else shutil.ignore_patterns("processed", "reports")
    shutil.copytree(source, target, ignore=ignore)
    return target


def _run_fleet(root: Path, workers: int = 1, scheduler: str | None = None):
    paths = Paths.at(root)
    config = load_config(paths.params)
    run_stage("calibrate", config, paths)
    tasks = [DriveTask(d, PER_DRIVE_STAGES) for d in config.drives]
    return run_tasks(config, paths, tasks, workers=workers, scheduler=scheduler)


def _git(root: Path, *args: str) -> str:
    identity = ("-c", "user.name=test", "-c", "user.email=test@example.com")
    done = subprocess.run(
        ["git", "-C", str(root), *identity, *args], capture_output=True, text=True, check=True
    )
    return done.stdout.strip()


def _rewrite_drive(root: Path, drive_id: str, seed: int) -> None:
    """A new recording of one drive: same spec, other seed."""
    paths = Paths.at(root)
    vehicles = sorted(p.stem for p in paths.raw_vehicles.glob("fleet-*.yaml"))
    spec = next(
        s
        for s in fleet_specs(N_DRIVES, vehicles, section_length_m=SECTION_M)
        if s.drive_id == drive_id
    )
    spec = dataclasses.replace(spec, seed=seed)
    write_raw_drive(paths, synthesize_drive(spec, read_vehicle(paths, spec.vehicle_id)))


@pytest.fixture(scope="module")
def fleet_raw(tmp_path_factory) -> Path:
    """A repository with a synthetic fleet of three short drives, two vehicles (no outputs)."""
    root = tmp_path_factory.mktemp("fleet") / "raw-only"
    (root / "raw").mkdir(parents=True)
    shutil.copytree(ROOT / "raw" / "vehicles", root / "raw" / "vehicles")
    shutil.copytree(ROOT / "raw" / "calibration", root / "raw" / "calibration")
    _params(root, ["x"])
    specs = write_synthetic_fleet(
        Paths.at(root), N_DRIVES, n_vehicles=2, section_length_m=SECTION_M
    )
    _params(root, [s.drive_id for s in specs])
    # a git checkout: every copy's pages name its commit (the S3 test's driver is a clone)
    _git(root, "init", "-q")
    _git(root, "add", "-A")
    _git(root, "commit", "-q", "-m", "a synthetic fleet")
    return root


@pytest.fixture(scope="module")
def serial(fleet_raw, tmp_path_factory) -> Path:
    root = _copy(fleet_raw, tmp_path_factory.mktemp("serial") / "repo", with_outputs=False)
    outcomes = _run_fleet(root, workers=1)
    assert [o.status for o in outcomes] == ["ok"] * N_DRIVES, [o.line() for o in outcomes]
    return root


@pytest.mark.slow  # the serial fleet run (~30 s) and one more
def test_parallel_processes_write_the_serial_bytes(serial, fleet_raw, tmp_path):
    root = _copy(fleet_raw, tmp_path / "repo", with_outputs=False)
    outcomes = _run_fleet(root, workers=2)
    assert all(o.status == "ok" and o.ran == PER_DRIVE_STAGES for o in outcomes)
    assert all(o.peak_rss_MB > 50 for o in outcomes)
    expected = _hashes(serial)
    # every per-drive table and report, and the manifests
    assert any("/.manifest/" in name for name in expected)
    assert len(expected) > N_DRIVES * 15
    assert _hashes(root) == expected


def _free_port() -> int:
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture()
def s3_store(monkeypatch):
    """A local S3-compatible server (moto) with an empty bucket: (url, storage options)."""
    pytest.importorskip("s3fs")
    server_module = pytest.importorskip("moto.server")
    for key, value in {
        "AWS_ACCESS_KEY_ID": "testing",
        "AWS_SECRET_ACCESS_KEY": "testing",
        "AWS_DEFAULT_REGION": "us-east-1",
    }.items():
        monkeypatch.setenv(key, value)  # inherited by the cluster's workers
    port = _free_port()
    server = server_module.ThreadedMotoServer(ip_address="127.0.0.1", port=port, verbose=False)
    server.start()
    options = (("endpoint_url", f"http://127.0.0.1:{port}"),)
    # moto keeps its buckets in this process across servers: start from none
    reset = urllib.request.Request(f"{options[0][1]}/moto-api/reset", method="POST")
    urllib.request.urlopen(reset, timeout=30).close()
    fs, _ = remote.filesystem("s3://fleet", dict(options))
    fs.mkdir("fleet")
    yield "s3://fleet/repo", options
    server.stop()


@pytest.mark.slow  # the serial fleet run (~30 s) and one more
def test_dask_workers_without_the_repository_write_the_serial_bytes_to_s3_and_retry_a_kill(
    serial, fleet_raw, tmp_path, monkeypatch, s3_store
):
    """Workers in empty folders of their own, inputs and outputs in S3: the serial bytes, the
    drive pages naming the driver's commit (their scratch folders are no checkout)."""
    distributed = pytest.importorskip("distributed")
    import dask

    url, options = s3_store
    store = Store(url, options)
    # the store: the raw inputs and what the serial run made but simulate and later stages
    fs, root = remote.filesystem(url, dict(options))
    kept = [
        name
        for name in [
            *_hashes(serial),
            *(p.relative_to(serial).as_posix() for p in (serial / "raw").rglob("*") if p.is_file()),
        ]
        if not name.startswith(("processed/simulated/", "reports/drives/"))
        and not name.startswith("raw/calibration")
    ]
    remote.upload(fs, root, kept, serial)
    # the driver: a sparse clone of the fleet's repository with params, vehicles and
    # calibration sessions; no drive, no output
    driver = tmp_path / "driver"
    subprocess.run(["git", "clone", "-q", "--sparse", str(fleet_raw), str(driver)], check=True)
    _git(driver, "sparse-checkout", "add", "raw/vehicles", "raw/calibration")
    commit = _git(driver, "rev-parse", "HEAD")
    assert commit == _git(serial, "rev-parse", "HEAD")
    paths = Paths.at(driver)
    config = load_config(paths.params)
    drives = config.drives
    run_stage("calibrate", config, paths)
    remote.push_inputs(paths, url, (), dict(options))
    # the first drive's worker dies once halfway through writing its simulation, then works
    # (the dask worker processes start after this and inherit the environment)
    marker = tmp_path / "once.marker"
    monkeypatch.setenv(FAULT_ENV, f"{drives[0]}:simulate:{marker}")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(FAULT_DIR), str(ROOT)]))
    # the workers start in an empty folder, their scratch in dask's own worker folders
    elsewhere, space = tmp_path / "elsewhere", tmp_path / "dask-space"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        with distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            memory_limit="1.5GiB",
            dashboard_address=None,
            local_directory=str(space),
        ) as cluster:
            tasks = [DriveTask(d, PER_DRIVE_STAGES) for d in drives]
            outcomes = run_tasks(
                config, paths, tasks, scheduler=cluster.scheduler_address, store=store
            )
    assert [o.status for o in outcomes] == ["ok"] * N_DRIVES, [o.line() for o in outcomes]
    # dask also fails the tasks queued on the dying worker (allowed-failures 0): retried too
    assert outcomes[0].attempts == 2 and all(o.attempts in (1, 2) for o in outcomes)
    for outcome in outcomes:
        assert outcome.skipped[:5] == PER_DRIVE_STAGES[:5]
        assert "simulate" in outcome.ran and "report" in outcome.ran
    assert marker.exists()  # the fault struck
    # no scratch folder is left (the killed one's went with its worker's folder); the workers
    # wrote nothing where they started nor in the driver's repository
    assert not list(space.rglob("fleet-*")) and not list(elsewhere.iterdir())
    assert not (driver / "processed" / "simulated").exists()
    assert not (driver / "raw" / "drives").exists()
    remote.pull_outputs(paths, url, drives, dict(options))
    expected = _hashes(serial)
    assert _hashes(driver) == expected
    for drive in drives:
        page = (driver / "reports" / "drives" / drive / "index.html").read_text()
        assert f"from commit {commit[:12]}," in page and f">{commit}</td>" in page
        assert "not a git checkout" not in page and "uncommitted changes)" not in page
    assert remote.drive_outputs_remote(fs, root, drives[0]) == remote.drive_outputs_local(
        paths, drives[0]
    )


#: This checkout's files that make a repository copy a DVC project like this one (no inputs,
#: no outputs): the code the stages' deps name, the stage graph, DVC's config and ignores.
DVC_PROJECT_FILES = (
    "dvc.yaml",
    ".dvcignore",
    ".dvc/config",
    ".dvc/.gitignore",
    "processed/.gitignore",
    "processed/quality/.gitignore",
    "reports/.gitignore",
)


def _dvc(root: Path, *args: str, **env: str) -> str:
    """``dvc ARGS`` in ``root`` (its stages would run this Python); stdout and stderr."""
    path = str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", "")
    done = subprocess.run(
        [sys.executable, "-m", "dvc", *args],
        cwd=root,
        env={**os.environ, "DVC_NO_ANALYTICS": "1", "PATH": path, **env},
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, f"dvc {' '.join(args)}:\n{done.stdout}{done.stderr}"
    return done.stdout + done.stderr


@pytest.mark.slow  # one drive: pages, dvc commit, push, clone, pull, repro (74 s at load 9)
def test_a_fresh_clone_dvc_pulls_the_outputs_from_s3_and_repro_has_nothing_to_do(
    serial, tmp_path, s3_store
):
    """The DVC remote on S3 (README "Sharing the outputs: a DVC remote"): the repository's
    outputs pushed, a colleague's fresh clone pulls them byte for byte and its ``dvc status``
    and ``dvc repro`` find nothing to do. The endpoint of the local server is set as a
    non-AWS store's would be, never committed: ``dvc remote modify --local`` where the outputs
    are pushed, ``AWS_ENDPOINT_URL`` in the clone."""
    pytest.importorskip("dvc_s3")
    from pipeline.stages import fleet as fleet_stage
    from pipeline.stages import report as report_stage

    url, options = s3_store
    endpoint = dict(options)["endpoint_url"]
    # a repository with every output: one drive of the serial fleet (its raw folder and the
    # outputs its manifests record, the vehicles and calibrations), its calibration and fleet
    # pages, this checkout's code and DVC files; dvc.lock recorded. One drive: the transfers
    # cost per file (about 100 files here)
    drive = load_config(serial / "params.yaml").drives[0]
    outputs = remote.drive_outputs_local(Paths.at(serial), drive)
    assert set(outputs) == {n for n in _hashes(serial) if f"/{drive}" in n}
    repo = tmp_path / "repo"
    for folder in ("raw/vehicles", "raw/calibration", f"raw/drives/{drive}"):
        shutil.copytree(serial / folder, repo / folder)
    shutil.copytree(serial / "processed/calibration", repo / "processed/calibration")
    for name in outputs:
        (repo / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(serial / name, repo / name)
    params = yaml.safe_load((serial / "params.yaml").read_text())
    (repo / "params.yaml").write_text(
        yaml.safe_dump({**params, "drives": [drive]}, sort_keys=False)
    )
    shutil.copytree(ROOT / "pipeline", repo / "pipeline", ignore=shutil.ignore_patterns("__py*"))
    for name in DVC_PROJECT_FILES:
        (repo / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / name, repo / name)
    paths = Paths.at(repo)
    config = load_config(paths.params)
    report_stage.finish(config, paths)
    fleet_stage.run(config, paths, config.drives)
    _git(repo, "init", "-q")
    _dvc(repo, "remote", "add", "--default", "store", "s3://fleet/dvc")
    _dvc(repo, "remote", "modify", "--local", "store", "endpointurl", endpoint)
    _dvc(repo, "commit", "--force")
    _git(repo, "add", "-A")
    _git(repo, "commit", "-q", "-m", "the fleet with its outputs")
    committed = _git(repo, "show", "HEAD:.dvc/config")
    assert "s3://fleet/dvc" in committed and endpoint not in committed
    assert "testing" not in committed and ".dvc/config.local" not in _git(repo, "ls-files")
    # one transfer at a time: moto's server answers concurrent connections slowly (this pull
    # took 29 s with DVC's default jobs, 5 s with one)
    pushed = _dvc(repo, "push", "--jobs", "1")
    fs, _ = remote.filesystem(url, dict(options))
    assert fs.find("fleet/dvc") and "pushed" in pushed, pushed

    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(repo), str(clone)], check=True)
    assert not (clone / "processed" / "signals").exists()  # git holds no cached output
    _dvc(clone, "pull", "--jobs", "1", AWS_ENDPOINT_URL=endpoint)
    assert "Data and pipelines are up to date." in _dvc(clone, "status")
    repro = _dvc(clone, "repro")
    assert "Running stage" not in repro and "Data and pipelines are up to date." in repro, repro
    expected = _hashes(repo)
    assert len(expected) > 30 and any("/.manifest/" in n for n in expected)
    assert any(n.startswith("reports/fleet/") for n in expected)
    assert _hashes(clone) == expected


@pytest.mark.slow  # the serial fleet run (~30 s) and one more
def test_unchanged_drives_are_skipped_and_a_changed_one_reruns(serial, tmp_path):
    root = _copy(serial, tmp_path / "repo", with_outputs=True)
    before = _mtimes(root)
    outcomes = _run_fleet(root, workers=1)
    assert all(o.ran == () and o.skipped == PER_DRIVE_STAGES for o in outcomes)
    assert _mtimes(root) == before

    drives = load_config(root / "params.yaml").drives
    _rewrite_drive(root, drives[1], seed=999)
    outcomes = _run_fleet(root, workers=1)
    assert [o.ran for o in outcomes] == [(), PER_DRIVE_STAGES, ()]
    after = _mtimes(root)
    changed = {name for name in after if after[name] != before.get(name)}
    assert changed and all(drives[1] in name for name in changed), sorted(changed)
    assert any(name.startswith("processed/simulated/") for name in changed)

    # a params key read by one stage reruns that stage and the stages reading what changed:
    # the intervals (report), not the sections' roughness (compare), nor simulate, which
    # does not read roughness at all
    params = yaml.safe_load((root / "params.yaml").read_text())
    params["roughness"]["interval_m"] = 50.0
    (root / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    outcomes = _run_fleet(root, workers=1)
    for outcome in outcomes:
        assert outcome.ran == ("roughness", "report")
        assert outcome.skipped == tuple(
            s for s in PER_DRIVE_STAGES if s not in ("roughness", "report")
        )


@pytest.mark.slow  # the serial fleet run (~30 s) and one more
def test_a_killed_worker_is_retried_then_reported_and_leaves_nothing_partial(serial, tmp_path):
    root = _copy(serial, tmp_path / "repo", with_outputs=True)
    drives = load_config(root / "params.yaml").drives
    _rewrite_drive(root, drives[0], seed=1234)
    env = {
        **os.environ,
        FAULT_ENV: f"{drives[0]}:smooth",
        "PYTHONPATH": os.pathsep.join([str(FAULT_DIR), str(ROOT)]),
    }
    completed = subprocess.run(
        [sys.executable, "-m", "pipeline", "--root", str(root), "fleet", "--workers", "2"],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert completed.returncode == 1, completed.stdout + completed.stderr
    errors = [line for line in completed.stderr.splitlines() if line.startswith("error:")]
    assert errors == [
        f"error: {drives[0]}: FAILED at stage smooth after 2 attempts: worker died: worker signal 9"
    ]
    assert f"2 of {N_DRIVES} drives ok" in completed.stdout
    assert not list(root.rglob("*.tmp"))
    paths = Paths.at(root)
    # the failed drive keeps its fresh new ingest and loads, nothing of smooth or later
    for stage in ("smooth", "segment", "roughness", "simulate", "compare", "report"):
        for path in incremental.output_paths(paths, stage, drives[0]):
            assert not path.exists(), path
        assert not incremental.manifest_path(paths, stage, drives[0]).exists()
    for stage in ("ingest", "loads"):
        expected = incremental.expected_record(load_config(paths.params), paths, stage, drives[0])
        assert incremental.is_fresh(paths, stage, drives[0], expected)
    # the other drives are untouched and in the fleet report
    report = (root / "reports" / "fleet" / "index.html").read_text()
    assert drives[1] in report and drives[2] in report and drives[0] not in report


@pytest.mark.slow  # the serial fleet run (~30 s) and one more
def test_dvc_stage_fans_out_and_prunes_removed_drives(serial, tmp_path):
    root = _copy(serial, tmp_path / "repo", with_outputs=True)
    params = yaml.safe_load((root / "params.yaml").read_text())
    kept = params["drives"][1:]
    params["drives"] = kept
    params["fleet"]["workers"] = 2
    (root / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    before = _mtimes(root)
    paths = Paths.at(root)
    run_stage("roughness", load_config(paths.params), paths)
    removed = load_config(serial / "params.yaml").drives[0]
    assert not any(removed in p.name for p in (root / "processed" / "roughness").rglob("*"))
    assert (root / "processed" / "signals" / f"{removed}.parquet").exists()  # other stages
    after = _mtimes(root)
    assert {k: v for k, v in after.items() if removed not in k} == {
        k: v for k, v in before.items() if removed not in k
    }


def test_remove_temporaries_finds_what_a_killed_atomic_write_leaves(tmp_path):
    paths = Paths.at(tmp_path)
    leftovers = [
        paths.stage_dir("simulated") / ".d1.parquet.abc123.tmp",
        paths.quality_dir("smooth") / ".d1.parquet.x.tmp",
        paths.drive_report_dir("d1") / ".index.html.q.tmp",
    ]
    keep = [paths.stage_dir("simulated") / ".d10.parquet.abc.tmp", paths.table("signals", "d1")]
    for path in leftovers + keep:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"x")
    assert sorted(incremental.remove_temporaries(paths, "d1")) == sorted(leftovers)
    assert all(p.exists() for p in keep)


def test_drive_files_finds_the_drives_files_by_name_only(tmp_path):
    paths = Paths.at(tmp_path)
    mine = [
        paths.table("signals", "d1"),
        paths.quality("smooth", "d1"),
        paths.metrics("d1"),
        paths.identification_yaml("d1"),
        paths.drive_report_dir("d1") / "figures" / "a.png",
    ]
    others = [
        paths.table("signals", "d10"),
        paths.stage_dir("signals") / ".d1.parquet.x.tmp",
        paths.manifest("ingest", "d1"),
        paths.calibration_dir / "d1.json",
        paths.drive_report_dir("d10") / "index.html",
    ]
    for path in mine + others:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"x")
    assert sorted(incremental.drive_files(paths, "d1")) == sorted(mine)
