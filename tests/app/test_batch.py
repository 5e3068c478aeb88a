"""``roughsense batch`` on a local Dask cluster of two worker processes on the loopback: the run
folders are those of ``roughsense run``, failures (a corrupt bag, a bag without IMU, a worker
killed mid-task) are reported in their rows while the others complete, Ctrl-C keeps what
finished, a sweep runs every combination, and the pooled evaluation pools the runs' pairs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from roughsense.app.batch import batch, find_recordings, parse_sweep, read_labels, run_names
from roughsense.cli import main
from roughsense.config import Config, load_config
from roughsense.core.records import ImuBatch
from roughsense.errors import ArgumentError, ConfigError
from roughsense.io.bags import write_bag
from roughsense.io.costmap_file import load_costmap
from tests.synth import make_run

CFG = Config()
#: outputs whose values depend on the wall clock (block timings, seconds): compared without those
TIMED = {"updates.csv", "timing.csv", "summary.json"}


@pytest.fixture(scope="module")
def cluster():
    """Two worker processes on 127.0.0.1, no dashboard (the batch's own local cluster settings)."""
    from roughsense.app.cluster import cluster_client

    with cluster_client(workers=2) as client:
        yield client


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    """Three small simulated runs (ROS 2 sqlite3, ROS 2 mcap, ROS 1), a corrupt bag and one
    without an IMU topic, in one folder (the three good ones also in a sub-folder)."""
    d = tmp_path_factory.mktemp("fleet_in")
    good = [
        write_bag(d / "good" / "lake_a", make_run(seed=1, length=3.0), CFG.bag, fmt="ros2"),
        write_bag(d / "good" / "lake_b.mcap", make_run(seed=2, length=3.0), CFG.bag, fmt="ros2-mcap"),
        write_bag(d / "good" / "mine_c.bag", make_run(seed=3, length=3.0), CFG.bag, fmt="ros1"),
    ]
    corrupt = d / "corrupt.bag"
    corrupt.write_bytes(b"#ROSBAG V2.0\n" + b"\x00\x01not a bag" * 200)
    no_imu = write_bag(
        d / "no_imu.bag",
        [r for r in make_run(seed=4, length=2.0) if not isinstance(r, ImuBatch)],
        CFG.bag,
        fmt="ros1",
    )
    return {"folder": d, "good": good, "corrupt": corrupt, "no_imu": no_imu}


@pytest.fixture(scope="module")
def fleet(bags, cluster, tmp_path_factory):
    out = tmp_path_factory.mktemp("fleet_out")
    rows = []
    table = batch(
        [bags["folder"]],
        CFG,
        client=cluster,
        outdir=out,
        labels={"lake_*": "lakeshore", "mine_*": "mine"},
        on_row=rows.append,
    )
    return out, table, rows


def _same_files(a: Path, b: Path) -> None:
    names_a = sorted(p.name for p in a.iterdir())
    assert names_a == sorted(p.name for p in b.iterdir())
    for name in names_a:
        fa, fb = a / name, b / name
        if name == "costmap.npz":
            ca, cb = load_costmap(fa), load_costmap(fb)
            assert ca.geometry == cb.geometry and ca.names == cb.names and ca.meta == cb.meta
            for n in ca.names:
                assert np.array_equal(ca[n], cb[n], equal_nan=True), n
        elif name in TIMED:
            if name == "summary.json":
                sa, sb = json.loads(fa.read_text()), json.loads(fb.read_text())
                for s in (sa, sb):
                    s.pop("seconds"), s.pop("timing_mean_us")
                assert sa == sb
            else:
                da, db = pd.read_csv(fa), pd.read_csv(fb)
                # compile_s: numba compiling inside a block depends on what the process (a batch
                # worker, a fresh clone's cache) had compiled before, not on the run
                keep = [c for c in da.columns if not c.endswith("_us") and c != "compile_s"]
                pd.testing.assert_frame_equal(da[keep], db[keep])
        else:
            assert fa.read_bytes() == fb.read_bytes(), name


def test_run_folders_are_those_of_roughsense_run(fleet, bags, tmp_path):
    out, table, _ = fleet
    by_path = dict(zip(table["path"], table["run"]))
    for bag in bags["good"]:
        ref = tmp_path / Path(bag).name
        assert main(["run", str(bag), "-o", str(ref)]) == 0
        _same_files(out / by_path[str(bag)], ref)


def test_fleet_rows_and_failures(fleet, bags):
    out, table, rows = fleet
    assert len(table) == 5 and len(rows) == 5  # one on_row call per finished run
    t = table.set_index("run")
    assert set(t.index) == {"lake_a", "lake_b", "mine_c", "corrupt", "no_imu"}
    for run in ("lake_a", "lake_b", "mine_c"):
        r = t.loc[run]
        assert r["status"] == "ok" and r["error"] == ""
        assert r["updates"] == 12 and r["cells_known"] > 100 and r["cells_observed"] >= 10
        assert 9.0 < r["duration_s"] < 10.1  # 3 m at 0.3 m/s
        assert np.isfinite([r["alpha"], r["beta"], r["e_pc"], r["e_corrected"], r["wall_s"]]).all()
        assert r["worker"].startswith("tcp://127.0.0.1:")
        for m in ("paper", "footprint", "kriging", "corrected"):
            assert np.isfinite(r[f"improvement_{m}_pct"]), m
    assert t.loc["corrupt", "status"] == "failed" and "corrupt.bag" in t.loc["corrupt", "error"]
    assert t.loc["no_imu", "status"] == "failed" and "imu" in t.loc["no_imu", "error"].lower()
    assert t.loc["lake_a", "label"] == "lakeshore" and t.loc["mine_c", "label"] == "mine"
    # fleet.csv is the table; fleet.md has one row per run
    back = pd.read_csv(out / "fleet.csv", keep_default_na=False)
    assert back["run"].tolist() == table["run"].tolist()
    assert list(back.columns[:2]) == ["run", "label"] and "improvement_corrected_pct" in back
    md = (out / "fleet.md").read_text()
    assert all(f"| {run} |" in md for run in t.index) and "## Pooled: all runs" in md
    rows_md = md.split("\n\n")[1].splitlines()  # the fleet table: header, rule, one row per run
    assert len(rows_md) == 2 + len(table) and len({r.count("|") for r in rows_md}) == 1


def test_pooled_evaluation_pools_the_pairs(fleet):
    from roughsense.app.evaluate import evaluate_run

    out, table, _ = fleet
    ok = table[table["status"] == "ok"]
    per_run = {r.run: evaluate_run(r.outdir).pairs for r in ok.itertuples()}
    pooled = pd.read_csv(out / "fleet_eval_pairs.csv")
    assert len(pooled) == sum(len(p) for p in per_run.values()) == ok["pairs"].sum()
    assert sorted(set(pooled["run"])) == sorted(per_run)
    # the pooled mean error is the mean over every run's pairs
    allp = pd.concat(per_run.values())
    s = json.loads((out / "fleet_eval_summary.json").read_text())
    assert s["overall"]["e_pc_mean"] == pytest.approx(allp["e_pc"].mean(), rel=1e-12)
    lake = pd.read_csv(out / "fleet_eval_lakeshore_pairs.csv")
    assert sorted(set(lake["run"])) == ["lake_a", "lake_b"]
    assert (out / "fleet_eval_mine_models.csv").is_file() and (out / "fleet_error_vs_distance.png").is_file()
    info = json.loads((out / "fleet.json").read_text())
    assert info["status"] == {"ok": 3, "failed": 2} and set(info["pooled"]) == {
        "all runs",
        "lakeshore",
        "mine",
    }


def test_ctrl_c_cancels_the_rest_and_writes_what_finished(bags, cluster, tmp_path):
    seen = []

    def interrupt(row):
        seen.append(row["run"])
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        batch(bags["good"], CFG, client=cluster, outdir=tmp_path / "o", on_row=interrupt)
    back = pd.read_csv(tmp_path / "o" / "fleet.csv", keep_default_na=False).set_index("run")
    assert len(back) == 3 and back.loc[seen[0], "status"] == "ok"
    assert set(back["status"]) <= {"ok", "cancelled"} and "cancelled" in set(back["status"])
    assert "interrupted" in (tmp_path / "o" / "fleet.md").read_text()


def test_sweep_runs_every_combination_and_cli(bags, cluster, tmp_path):
    """The command line against the cluster's scheduler: two values of a key."""
    out = tmp_path / "sweep"
    addr = cluster.scheduler.address
    argv = ["batch", str(bags["good"][0]), "-o", str(out), "--scheduler", addr]
    assert main([*argv, "--set", "rls.forgetting=0.98,0.995", "--labels", "lake_a=x"]) == 0
    table = pd.read_csv(out / "fleet.csv", keep_default_na=False)
    assert len(table) == 2 and set(table["status"]) == {"ok"}
    assert table["setting"].tolist() == ["rls.forgetting=0.98", "rls.forgetting=0.995"]
    assert table["rls.forgetting"].tolist() == [0.98, 0.995]
    for r in table.to_dict(orient="records"):
        assert load_config(Path(r["outdir"]) / "config.yaml").rls.forgetting == r["rls.forgetting"]
        assert Path(r["outdir"]).parent.name == r["setting"]
    for s in ("rls.forgetting=0.98", "rls.forgetting=0.995"):
        assert (out / s / "fleet_eval_summary.json").is_file() and (
            out / s / "fleet_eval_x_pairs.csv"
        ).is_file()


# ------------------------------------------------------------------------- inputs, no cluster
def test_inputs_names_sweeps_labels(bags, tmp_path):
    found = find_recordings([bags["folder"]])
    assert [p.name for p in found] == ["corrupt.bag", "lake_a", "lake_b.mcap", "mine_c.bag", "no_imu.bag"]
    assert run_names([Path("a/sim/run"), Path("b/sim/run"), Path("x/other.bag")]) == [
        "a_sim_run",
        "b_sim_run",
        "other",
    ]
    with pytest.raises(ArgumentError, match="holds no recording"):
        find_recordings([tmp_path])
    with pytest.raises(ArgumentError, match="not a bag"):
        (tmp_path / "x.txt").write_text("")
        find_recordings([tmp_path / "x.txt"])
    assert parse_sweep(["rls.forgetting=0.98,0.995", "grid.fill_from_coarse=true"]) == {
        "rls.forgetting": [0.98, 0.995],
        "grid.fill_from_coarse": [True],
    }
    assert parse_sweep(["rls.alpha_bounds=[0, 2],[0, 5]"]) == {"rls.alpha_bounds": [[0, 2], [0, 5]]}
    with pytest.raises(ArgumentError, match="SECTION.KEY=VALUE"):
        parse_sweep(["forgetting"])
    with pytest.raises(ConfigError, match="nosuch"):
        batch(bags["good"][:1], CFG, outdir=tmp_path / "o", sweep={"rls.nosuch": [1]})
    (tmp_path / "labels.csv").write_text("run,label\nlake_*,lakeshore\n")
    assert read_labels([str(tmp_path / "labels.csv"), "mine_c=mine"]) == {
        "lake_*": "lakeshore",
        "mine_c": "mine",
    }


def test_worker_killed_mid_task_is_reported(bags, cluster, tmp_path):
    """A worker process dies (SIGKILL) while it runs one recording: that row says so, the others
    are complete, and the cluster carries on (the nanny starts a new worker)."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class KillOnStart(WorkerPlugin):
        def __init__(self, marker: str):
            self.marker = marker

        def transition(self, key, start, finish, **kwargs):
            if finish == "executing" and self.marker in str(key):
                import os
                import signal
                import threading

                # mid-task: the run has started when the process is killed
                threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGKILL)).start()

    cluster.register_plugin(KillOnStart("-mine_c-"), name="kill-mine")
    try:
        table = batch(bags["good"][1:], CFG, client=cluster, outdir=tmp_path / "o")
    finally:
        cluster.unregister_worker_plugin("kill-mine")
    t = table.set_index("run")
    assert t.loc["mine_c", "status"] == "failed"
    assert "worker process died" in t.loc["mine_c", "error"]
    for run in ("lake_b",):
        assert t.loc[run, "status"] == "ok" and t.loc[run, "updates"] == 12
        assert (tmp_path / "o" / run / "costmap.npz").is_file()
    assert pd.read_csv(tmp_path / "o" / "fleet.csv")["status"].tolist() == t["status"].tolist()
    cluster.wait_for_workers(2, timeout=60)
