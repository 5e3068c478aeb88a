"""Run the fuzz targets of ``fuzz/targets.py`` under atheris (coverage-guided, libFuzzer) with a
time budget each, and print what they did: executions, corpus size, crashes (inputs that made a
reader raise something else than its one-line error, hang or run out of memory).

    python fuzz/run.py --seconds 120                 # every target, 2 min each
    python fuzz/run.py --seconds 300 cloud_ply imu_csv

Corpora and crash inputs go to ``fuzz/out/TARGET/`` (kept between runs: a later run starts from
what an earlier one found). A crash input replays with ``python fuzz/targets.py TARGET FILE``.
Where atheris cannot be installed (it has wheels for CPython <= 3.11 on Linux), the property
tests run instead with many more examples (``ROUGHSENSE_PROPERTY_SCALE``). Not part of
``make test``: ``make fuzz``.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import re
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
OUT = HERE / "out"


def _seed(name: str, corpus: Path) -> None:
    if any(corpus.iterdir()):
        return
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(HERE))
    import targets

    for k, data in enumerate(targets.TARGETS[name][1]()):
        (corpus / f"seed-{k}").write_bytes(data)


def run_target(name: str, seconds: int, rss_mb: int) -> dict:
    out = OUT / name
    corpus = out / "corpus"
    corpus.mkdir(parents=True, exist_ok=True)
    _seed(name, corpus)
    before = {p.name for p in out.iterdir()}
    log = out / "fuzz.log"
    cmd = [
        sys.executable,
        str(HERE / "targets.py"),
        name,
        f"-max_total_time={seconds}",
        "-timeout=30",
        f"-rss_limit_mb={rss_mb}",
        f"-artifact_prefix={out}/",
        "-print_final_stats=1",
        str(corpus),
    ]
    t0 = time.monotonic()
    with open(log, "w") as fh:
        code = subprocess.run(
            cmd, stdout=fh, stderr=subprocess.STDOUT, cwd=ROOT, timeout=seconds + 600
        ).returncode
    text = log.read_text(errors="replace")
    execs = re.findall(r"stat::number_of_executed_units:\s*(\d+)", text) or re.findall(
        r"^#(\d+)\s", text, re.M
    )
    crashes = sorted(
        p.name
        for p in out.iterdir()
        if p.name not in before and p.name.startswith(("crash-", "timeout-", "oom-", "leak-"))
    )
    return {
        "target": name,
        "seconds": round(time.monotonic() - t0),
        "execs": int(execs[-1]) if execs else 0,
        "corpus": sum(1 for _ in corpus.iterdir()),
        "crashes": crashes,
        "exit": code,
        "log": log,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("targets", nargs="*", help="targets (default: all)")
    ap.add_argument("--seconds", type=int, default=60, help="time budget per target [s] (default 60)")
    ap.add_argument("--rss-mb", type=int, default=4096, help="memory limit of a target [MB] (default 4096)")
    args = ap.parse_args(argv)
    if importlib.util.find_spec("atheris") is None:
        scale = max(1, args.seconds // 2)
        print(f"atheris is not installed: the property tests with {scale}x their examples instead")
        env = dict(os.environ, ROUGHSENSE_PROPERTY_SCALE=str(scale))
        return subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "tests/property"], cwd=ROOT, env=env
        ).returncode
    sys.path.insert(0, str(HERE))
    import targets

    names = args.targets or list(targets.TARGETS)
    unknown = [n for n in names if n not in targets.TARGETS]
    if unknown:
        print(
            f"error: unknown target(s) {', '.join(unknown)} (known: {', '.join(targets.TARGETS)})",
            file=sys.stderr,
        )
        return 2
    rows = []
    for n in names:
        r = run_target(n, args.seconds, args.rss_mb)
        rows.append(r)
        print(
            f"{r['target']:<20} {r['seconds']:>5} s {r['execs']:>9} execs  corpus {r['corpus']:>5}  "
            f"crashes {len(r['crashes'])}"
            + (f"  ({', '.join(r['crashes'])}; see {r['log']})" if r["crashes"] else ""),
            flush=True,
        )
    total = sum(r["execs"] for r in rows)
    bad = sum(len(r["crashes"]) for r in rows)
    print(f"total: {total} executions, {bad} crash input(s)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
