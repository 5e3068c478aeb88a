"""The run's figures drawn by a second process (roughsense.app.figure_process): the same files,
byte for byte, as drawn in the run's own process; a process that fails or dies leaves the figures
to the run itself; none is started for a small bag."""

from __future__ import annotations

import pytest

from roughsense.app import figure_process
from roughsense.cli import main
from roughsense.config import Config
from roughsense.io.bags import write_bag
from tests.synth import make_run

CFG = Config()
FIGURES = ("maps.png", "correction.png", "rls.png")


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    recs = make_run(seed=7, length=2.0)
    return write_bag(tmp_path_factory.mktemp("bag") / "run.mcap", recs, CFG.bag, fmt="ros2-mcap")


def _run(bag, out, monkeypatch, process: str) -> dict[str, bytes]:
    monkeypatch.setenv("ROUGHSENSE_FIGURE_PROCESS", process)
    assert main(["run", str(bag), "-o", str(out)]) == 0
    assert figure_process.current() is None  # stopped at the end of the command
    return {p.name: p.read_bytes() for p in sorted(out.iterdir())}


def test_figures_of_the_second_process_are_the_same_files(bag, tmp_path, monkeypatch):
    here = _run(bag, tmp_path / "here", monkeypatch, "0")
    there = _run(bag, tmp_path / "there", monkeypatch, "1")
    assert sorted(here) == sorted(there)
    for name in FIGURES:
        assert here[name] == there[name], name
    for name in ("costmap.npz", "cells.csv", "predictions.csv", "costmap_v_corrected.ply"):
        assert here[name] == there[name], name


def test_a_failed_process_leaves_the_figures_to_the_run(bag, tmp_path, monkeypatch):
    class Broken(figure_process.FigureProcess):
        def __init__(self):
            super().__init__()
            self.popen.kill()  # dies before it gets its jobs

    monkeypatch.setattr(figure_process, "FigureProcess", Broken)
    files = _run(bag, tmp_path / "o", monkeypatch, "1")
    assert all(files[n][:8] == b"\x89PNG\r\n\x1a\n" for n in FIGURES)


def test_jobs_that_raise_come_back_as_none():
    fp = figure_process.FigureProcess()
    try:
        res = fp.submit([("rls", (None, "/nonexistent/x.png"), {})]).result()
    finally:
        fp.stop()
    assert res == [None]


def test_not_started_for_a_small_bag(bag, monkeypatch):
    monkeypatch.delenv("ROUGHSENSE_FIGURE_PROCESS", raising=False)
    assert bag.stat().st_size < figure_process.MIN_BAG_BYTES
    assert not figure_process.wanted(bag)


def test_not_started_without_a_free_core(tmp_path, monkeypatch):
    big = tmp_path / "big.bag"
    with open(big, "wb") as f:
        f.truncate(figure_process.MIN_BAG_BYTES)  # sparse: no disk used
    monkeypatch.delenv("ROUGHSENSE_FIGURE_PROCESS", raising=False)
    monkeypatch.setattr(figure_process.os, "cpu_count", lambda: 2)
    monkeypatch.setattr(figure_process.os, "getloadavg", lambda: (0.3, 0.3, 0.3))
    assert figure_process.wanted(big)
    monkeypatch.setattr(figure_process.os, "getloadavg", lambda: (1.9, 1.0, 1.0))  # both cores busy
    assert not figure_process.wanted(big)
    monkeypatch.setattr(figure_process.os, "cpu_count", lambda: 1)
    monkeypatch.setattr(figure_process.os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    assert not figure_process.wanted(big)
