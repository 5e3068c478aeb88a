"""A fleet of recorded runs (a field season, several rovers, a sweep of configs) replayed on a
Dask cluster, one task per recording and setting, with a fleet summary and a pooled evaluation.

    >>> table = batch(["season/"], cfg, outdir="fleet/", workers=2)
    >>> table = batch(bags, cfg, client=client, sweep={"rls.forgetting": [0.98, 0.995]},
    ...               labels={"lake_*": "lakeshore", "mine_*": "mine"})
    >>> table[["run", "status", "e_pc", "e_corrected", "improvement_corrected_pct"]]

Each task is :func:`roughsense.app.pipeline.run_bag` of one recording into its own run folder
(the files ``roughsense run`` writes, nothing else), then the paper's evaluation of that folder
(:func:`roughsense.app.evaluate.evaluate_run`, not written into it). What travels: the task
gets the recording's *path*, the config and the run folder's path (the files must be on storage
the workers see, and the output folder too); it returns its row and its (prediction,
observation) pairs, small tables. The client writes into ``outdir``:

- ``fleet.csv`` / ``fleet.md``: one row per run — status (ok / partial / failed / cancelled),
  error, duration, updates, cells, alpha, beta, the mean error and the improvement over V_pc of
  every correction model (the rows of :func:`roughsense.app.evaluate.model_table`), problems,
  wall time, worker;
- the pooled evaluation of the (prediction, observation) pairs of every run that produced some
  (``fleet_eval_*``: error vs distance, bands with the Wilcoxon test, models; per label
  ``fleet_eval_<label>_*``) and ``fleet_error_vs_distance.png`` (one curve per label);
- ``fleet.json``: the inputs, the sweep, the labels and the pooled overall errors.

A sweep (``{"rls.forgetting": [0.98, 0.995], "grid.resolution": [0.25, 0.5]}``) runs every
combination; each setting has its own folder (``outdir/<key=value__...>/<run>``) and its own
pooled evaluation. A recording that fails (unreadable, missing topics, its worker process killed)
is reported in its row and the others go on; Ctrl-C cancels what has not finished, writes the
summary of what has, and re-raises KeyboardInterrupt.
"""

from __future__ import annotations

import fnmatch
import itertools
import json
import os
import re
import time
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from roughsense.app.signals import held
from roughsense.config import Config
from roughsense.errors import ArgumentError, ConfigError, RoughSenseError
from roughsense.io import runfolder as rf

#: model names of the evaluation, in the order the fleet table lists them
MODELS = ("pc", "paper", "footprint", "regression", "kriging", "full", "corrected")
BAG_SUFFIXES = (".bag", ".mcap", ".db3")
STATUSES = ("ok", "partial", "failed", "cancelled")


# ------------------------------------------------------------------------------- the inputs
def find_recordings(paths: Iterable[str | os.PathLike], exclude: Sequence[Path] = ()) -> list[Path]:
    """The recordings named by ``paths``: a bag file (``.bag``, ``.mcap``, ``.db3``), a ROS 2
    bag folder (with ``metadata.yaml``), or a folder searched (recursively) for those. In the
    order given, each folder's sorted; a recording found twice is listed once; folders under
    ``exclude`` (the output folder) are skipped."""
    out: list[Path] = []
    seen: set[Path] = set()
    skip = [Path(e).resolve() for e in exclude]

    def add(p: Path) -> None:
        r = p.resolve()
        if r not in seen:
            seen.add(r)
            out.append(p)

    for arg in paths:
        p = Path(arg)
        if not p.exists():
            raise ArgumentError(
                f"{p} does not exist (expected a bag file, a ROS 2 bag folder or a folder of them)"
            )
        if p.is_file():
            if p.suffix.lower() not in BAG_SUFFIXES:
                raise ArgumentError(
                    f"{p}: not a bag (expected {', '.join(BAG_SUFFIXES)} or a ROS 2 bag folder)"
                )
            add(p)
            continue
        if (p / "metadata.yaml").is_file():
            add(p)
            continue
        found = _search(p, skip)
        if not found:
            raise ArgumentError(
                f"folder {p} holds no recording (no {', '.join(BAG_SUFFIXES)} file, no ROS 2 bag folder)"
            )
        for f in found:
            add(f)
    return out


def _search(folder: Path, skip: list[Path]) -> list[Path]:
    found: list[Path] = []
    for root, dirs, files in os.walk(folder):
        r = Path(root)
        if any(r.resolve() == s or s in r.resolve().parents for s in skip):
            dirs[:] = []
            continue
        dirs.sort()
        if (r / "metadata.yaml").is_file():  # a ROS 2 bag folder: the bag, not its files
            found.append(r)
            dirs[:] = []
            continue
        dirs[:] = [d for d in dirs if not d.startswith(".")]
        found.extend(r / f for f in files if Path(f).suffix.lower() in BAG_SUFFIXES)
    return sorted(found, key=lambda q: q.parts)


def run_names(recordings: Sequence[Path]) -> list[str]:
    """A run-folder name per recording: the bag's name without its suffix (``.bag``, ``.mcap``,
    ``.db3``, also on a ROS 2 bag folder); a name that repeats
    takes its parent folders' names too (``sim/run`` and ``sim2/run`` → ``sim_run``, ``sim2_run``)."""

    def name(p: Path, depth: int) -> str:
        parts = [p.stem if p.is_file() or p.suffix.lower() in BAG_SUFFIXES else p.name]
        for parent in list(p.resolve().parents)[: depth - 1]:
            parts.insert(0, parent.name)
        return "_".join(x for x in parts if x) or "run"

    names = [name(p, 1) for p in recordings]
    for depth in range(2, 8):
        dup = {n for n in names if names.count(n) > 1}
        if not dup:
            break
        names = [name(p, depth) if n in dup else n for p, n in zip(recordings, names)]
    counts: dict[str, int] = {}
    final = []
    for n in names:  # still equal (same names all the way up): numbered
        k = counts.get(n, 0)
        counts[n] = k + 1
        final.append(n if k == 0 else f"{n}_{k + 1}")
    return final


def parse_sweep(items: Iterable[str]) -> dict[str, list]:
    """``["rls.forgetting=0.98,0.995", "grid.resolution=0.25"]`` → ``{key: [values]}`` (each value
    read as YAML: numbers, true / false, strings; a list in brackets stays one value)."""
    import yaml

    out: dict[str, list] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or "." not in key or not text.strip():
            raise ArgumentError(
                f"--set {item!r}: expected SECTION.KEY=VALUE[,VALUE...], e.g. rls.forgetting=0.98,0.995"
            )
        vals = []
        for v in _split_top(text):
            try:
                vals.append(yaml.safe_load(v))
            except yaml.YAMLError:
                vals.append(v)
        out[key] = vals
    return out


def _split_top(text: str) -> list[str]:
    """Split on commas outside brackets."""
    parts, depth, cur = [], 0, ""
    for ch in text:
        if ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        if ch == "," and depth == 0:
            parts.append(cur.strip())
            cur = ""
        else:
            cur += ch
    parts.append(cur.strip())
    return [p for p in parts if p]


def settings_of(cfg: Config, sweep: Mapping[str, Sequence] | None) -> list[tuple[str, dict, Config]]:
    """Every combination of the sweep as ``(name, {key: value}, config)`` (one ``("", {}, cfg)``
    without a sweep); every combination is checked before anything runs."""
    if not sweep:
        return [("", {}, cfg)]
    keys = list(sweep)
    out = []
    for combo in itertools.product(*(list(sweep[k]) for k in keys)):
        values = dict(zip(keys, combo))
        over: dict = {}
        for k, v in values.items():
            sec, _, name = k.partition(".")
            over.setdefault(sec, {})[name] = v
        try:
            c = cfg.replace(**over)
        except ConfigError as e:
            raise ConfigError(f"sweep setting {values}: {e}") from None
        name = "__".join(f"{k}={_fmt(v)}" for k, v in values.items())
        out.append((_safe(name), values, c))
    return out


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v).lower() if isinstance(v, bool) else str(v)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._=+-]+", "-", name).strip("-") or "setting"


def read_labels(spec: Sequence[str] | Mapping[str, str] | None) -> dict[str, str]:
    """Labels as ``{pattern: label}``: a mapping, or items ``PATTERN=LABEL`` (fnmatch on the run
    name or the recording's path) and files (``.csv`` with columns run or path, and label;
    ``.yaml`` / ``.json`` mapping patterns to labels)."""
    if not spec:
        return {}
    if isinstance(spec, Mapping):
        return {str(k): str(v) for k, v in spec.items()}
    out: dict[str, str] = {}
    for item in spec:
        p = Path(item)
        if "=" not in item and p.is_file():
            out.update(_labels_file(p))
            continue
        pat, sep, label = item.partition("=")
        if not sep or not pat or not label:
            raise ArgumentError(f"--labels {item!r}: expected PATTERN=LABEL or a .csv / .yaml file of them")
        out[pat] = label
    return out


def _labels_file(p: Path) -> dict[str, str]:
    if p.suffix.lower() == ".csv":
        try:
            df = pd.read_csv(p, dtype=str)
        except Exception as e:  # noqa: BLE001 - any parser error is the user's file: one line
            raise ArgumentError(f"labels file {p} is not a readable CSV: {e}") from None
        col = "run" if "run" in df else "path" if "path" in df else None
        if col is None or "label" not in df:
            raise ArgumentError(f"labels file {p}: expected columns run (or path) and label")
        return dict(zip(df[col].astype(str), df["label"].astype(str)))
    import yaml

    try:
        data = yaml.safe_load(p.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ArgumentError(f"labels file {p} is not readable YAML / JSON: {e}") from None
    if not isinstance(data, dict):
        raise ArgumentError(f"labels file {p}: expected a mapping of run patterns to labels")
    return {str(k): str(v) for k, v in data.items()}


def label_of(name: str, path: Path, labels: Mapping[str, str]) -> str:
    """The label of a run: the first pattern matching its name, its path or the path's name."""
    for pat, label in labels.items():
        if any(fnmatch.fnmatchcase(s, pat) for s in (name, str(path), path.name, path.stem)):
            return label
    return ""


# ---------------------------------------------------------------------------------- the task
@dataclass(frozen=True)
class RunTask:
    """One task: a recording, its run folder, the config of its setting."""

    index: int
    run: str
    path: str
    outdir: str
    cfg: Config
    setting: str = ""
    values: dict = field(default_factory=dict)
    label: str = ""
    engine: str | None = None


def base_row(task: RunTask) -> dict:
    """The columns of a row known before the run."""
    return {
        "run": task.run,
        "label": task.label,
        "setting": task.setting,
        **task.values,
        "path": task.path,
        "status": "",
        "error": "",
    }


def run_task(task: RunTask) -> tuple[dict, pd.DataFrame | None, pd.DataFrame | None]:
    """Task: replay one recording into its run folder and evaluate it. Returns its row, its
    (prediction, observation) pairs and its update timing (None where there are none)."""
    from roughsense.app.cluster import worker_name
    from roughsense.app.pipeline import run_bag
    from roughsense.errors import RunError

    t0 = time.perf_counter()
    row = base_row(task)
    res = None
    try:
        res = run_bag(task.path, task.cfg, outdir=task.outdir, progress=False, engine=task.engine)
        row["status"] = "ok"
    except RunError as e:
        res = getattr(e, "result", None)
        row["status"], row["error"] = "partial", str(e)
    except RoughSenseError as e:
        row["status"], row["error"] = "failed", str(e)
    except Exception as e:  # noqa: BLE001 - a bug or a library's error on odd data: this row, not the fleet
        last = traceback.extract_tb(e.__traceback__)[-1:]
        where = f" (at {Path(last[0].filename).name}:{last[0].lineno})" if last else ""
        row["status"], row["error"] = "failed", f"{type(e).__name__}: {e}{where}"
    pairs = timing = None
    if res is not None:
        row.update(_run_columns(res))
        pairs, timing, ev_cols, note = _evaluate(task)
        row.update(ev_cols)
        if note:
            row["error"] = "; ".join(x for x in (row["error"], note) if x)
    row["wall_s"] = time.perf_counter() - t0
    row["worker"] = worker_name()
    row["outdir"] = task.outdir
    return row, pairs, timing


def _run_columns(res) -> dict:
    s = res.summary()
    traj = res.trajectory
    dur = float(traj["t"].max() - traj["t"].min()) if len(traj) > 1 else 0.0
    return {
        "duration_s": dur,
        "updates": s["updates"],
        "cells_known": s["cells_known"],
        "cells_observed": s["cells_observed"],
        "imu_only": bool(s["imu_only"]),
        "alpha": s["alpha"],
        "beta": s["beta"],
        "n_problems": s["n_problems"],
        "problems": " | ".join(s["problems"][:3]),
        "replay_s": s["seconds"],
    }


def _evaluate(task: RunTask):
    """Pairs, update timing and the per-model columns of a run folder (none for an IMU-only run)."""
    from roughsense.app.evaluate import evaluate_run

    try:
        ev = evaluate_run(task.outdir, label=task.run)
    except RoughSenseError as e:
        return None, None, {}, f"not evaluated: {e}"
    cols: dict = {"pairs": int(ev.overall["n"])}
    models = ev.models.set_index("model") if len(ev.models) else pd.DataFrame()
    for m in MODELS:
        if m in models.index:
            cols[f"e_{m}"] = float(models.loc[m, "e_mean"])
            if m != "pc":
                cols[f"improvement_{m}_pct"] = float(models.loc[m, "improvement_pct"])
    pairs = ev.pairs.assign(run=task.run, label=task.label, setting=task.setting)
    upd = _update_timing(task.outdir)
    return pairs, upd, cols, ""


def _update_timing(outdir: str) -> pd.DataFrame | None:
    p = Path(outdir) / rf.UPDATES
    try:
        upd = pd.read_csv(p)
    except Exception:  # noqa: BLE001 - the timing is a side table: without it the row still stands
        return None
    keep = [c for c in upd.columns if c.endswith("_us") or c == "left_kx"]
    return upd[keep]


# -------------------------------------------------------------------------------- the client
@dataclass
class _Done:
    rows: dict = field(default_factory=dict)  # task index -> row
    pairs: dict = field(default_factory=dict)  # task index -> pairs
    timing: dict = field(default_factory=dict)


def batch(
    paths: Iterable[str | os.PathLike] | str | os.PathLike,
    cfg: Config | None = None,
    client=None,
    outdir: str | os.PathLike = "roughsense-batch",
    workers: int | None = None,
    scheduler: str | None = None,
    sweep: Mapping[str, Sequence] | None = None,
    labels: Sequence[str] | Mapping[str, str] | None = None,
    engine: str | None = None,
    progress: bool | None = None,
    on_row: Callable[[dict], object] | None = None,
) -> pd.DataFrame:
    """Replay every recording of ``paths`` (bags, ROS 2 bag folders, folders of them) once per
    setting of ``sweep`` on a Dask cluster and write the fleet summary into ``outdir`` (see the
    module doc). ``client``: a ``distributed.Client`` to use; else ``scheduler`` (an address) or
    a local cluster of ``workers`` processes (default one per core). ``on_row(row)`` is called
    as each run finishes. Returns the fleet table (one row per run and setting, in input order;
    ``table.attrs["outdir"]``, ``["written"]``, ``["interrupted"]``)."""
    from roughsense.app.cluster import cluster_client
    from roughsense.app.progress import bar

    cfg = cfg or Config()
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    out = Path(outdir)
    recordings = find_recordings(list(paths), exclude=[out])
    if engine is not None:
        from roughsense.core.roughness import get_engine

        get_engine(engine)
    names = run_names(recordings)
    lab = read_labels(labels)
    settings = settings_of(cfg, sweep)
    tasks: list[RunTask] = []
    for sname, values, c in settings:
        for name, p in zip(names, recordings):
            d = out / sname / name if sname else out / name
            tasks.append(
                RunTask(len(tasks), name, str(p), str(d), c, sname, values, label_of(name, p, lab), engine)
            )
    out.mkdir(parents=True, exist_ok=True)
    done = _Done()
    interrupted = False
    t0 = time.perf_counter()
    with cluster_client(client, workers, scheduler) as cl:
        from distributed import as_completed

        futs = {
            cl.submit(
                run_task,
                t,
                key=f"roughsense-run-{t.index}-{t.run}-{os.getpid()}-{time.time_ns()}",
                pure=False,
            ): t
            for t in tasks
        }
        try:
            with bar(total=len(tasks), desc="runs", unit="run", show=progress) as pb:
                for f in as_completed(futs):
                    t = futs[f]
                    row = _collect(f, t, done)
                    pb.update(1)
                    if on_row is not None:
                        on_row(row)
        except KeyboardInterrupt:
            interrupted = True
            pending = [f for f in futs if not f.done()]
            cl.cancel(pending)
            for f in futs:  # what finished meanwhile is kept
                t = futs[f]
                if t.index not in done.rows and f.done() and f.status in ("finished", "error"):
                    _collect(f, t, done)
    for t in tasks:
        if t.index not in done.rows:
            done.rows[t.index] = {
                **base_row(t),
                "status": "cancelled",
                "error": "not finished when the batch was interrupted",
                "outdir": t.outdir,
            }
    table = fleet_table([done.rows[t.index] for t in tasks])
    with held():  # the fleet tables end complete: a signal meanwhile is raised once they are
        written = write_fleet(
            out, table, done, settings, recordings, lab, time.perf_counter() - t0, interrupted
        )
    table.attrs.update(outdir=str(out), written=[str(w) for w in written], interrupted=interrupted)
    if interrupted:
        raise KeyboardInterrupt
    return table


def _collect(fut, task: RunTask, done: _Done) -> dict:
    """The row of a finished future (a task that raised or whose worker died: failed)."""
    if fut.status == "finished":
        try:
            row, pairs, timing = fut.result()
        except Exception as e:  # noqa: BLE001 - e.g. the result could not be deserialised: this row
            row, pairs, timing = _failed_row(task, e), None, None
    elif fut.status == "cancelled":
        row, pairs, timing = {**base_row(task), "status": "cancelled", "outdir": task.outdir}, None, None
    else:
        try:
            exc = fut.exception()
        except Exception as e:  # noqa: BLE001 - the scheduler lost it
            exc = e
        row, pairs, timing = _failed_row(task, exc), None, None
    fut.release()
    done.rows[task.index] = row
    if pairs is not None and len(pairs):
        done.pairs[task.index] = pairs
    if timing is not None and len(timing):
        done.timing[task.index] = timing
    return row


def _failed_row(task: RunTask, exc: BaseException | None) -> dict:
    name = type(exc).__name__ if exc is not None else "unknown error"
    if name == "KilledWorker":
        msg = (
            "its worker process died while running it (killed, or out of memory: the nanny restarts a "
            f"worker past 95 % of its memory share); {name}"
        )
        worker = getattr(exc, "last_worker", None)
        w = getattr(worker, "address", "") if worker is not None else ""
    else:
        msg, w = f"{name}: {exc}", ""
    return {**base_row(task), "status": "failed", "error": msg, "worker": w, "outdir": task.outdir}


FIRST = ["run", "label", "setting"]
LAST = ["n_problems", "problems", "wall_s", "worker", "outdir", "path"]


def fleet_table(rows: list[dict]) -> pd.DataFrame:
    """The rows as a table, columns in a fixed order (known columns first, models in MODELS order)."""
    df = pd.DataFrame(rows)
    if df.empty:
        return df
    order = [
        *FIRST,
        *[c for c in df.columns if c not in FIRST and c not in LAST and c not in _KNOWN],
        *_KNOWN,
        *LAST,
    ]
    cols = [c for c in dict.fromkeys(order) if c in df.columns]
    df = df[cols]
    if "setting" in df and not df["setting"].astype(bool).any():
        df = df.drop(columns="setting")
    return df


#: the fleet table's own columns, in their order (between FIRST and LAST)
_KNOWN = (
    "status",
    "error",
    "duration_s",
    "updates",
    "cells_known",
    "cells_observed",
    "imu_only",
    "alpha",
    "beta",
    "pairs",
    *[c for m in MODELS for c in (f"e_{m}", f"improvement_{m}_pct")],
    "replay_s",
)


# ------------------------------------------------------------------------------- the outputs
def pooled_evaluation(pairs: pd.DataFrame, timing: pd.DataFrame | None, label: str, edges=None):
    """The paper's evaluation of the pairs of several runs pooled (an
    :class:`~roughsense.app.evaluate.Evaluation`)."""
    from roughsense.app.evaluate import (
        Evaluation,
        band_tests,
        coverage,
        error_by_distance,
        model_table,
        overall,
        timing_summary,
    )

    tim = timing_summary(timing) if timing is not None and len(timing) else pd.DataFrame()
    return Evaluation(
        pairs,
        error_by_distance(pairs),
        band_tests(pairs, edges),
        overall(pairs),
        tim,
        label,
        models=model_table(pairs, edges),
        coverage=coverage(pairs),
        meta={"runs": sorted(set(pairs["run"])) if "run" in pairs else []},
    )


def _slug(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", label).strip("-") or "label"


def write_fleet(
    out: Path,
    table: pd.DataFrame,
    done: _Done,
    settings: list,
    recordings: Sequence[Path],
    labels: Mapping[str, str],
    seconds: float,
    interrupted: bool,
) -> list[Path]:
    """fleet.csv, fleet.md, fleet.json and the pooled evaluations (per setting, per label)."""
    from roughsense.io.atomic import atomic_write_text
    from roughsense.io.costmap_file import to_jsonable

    written: list[Path] = [atomic_write_text(out / rf.FLEET_CSV, table.to_csv(index=False))]
    pooled: dict[str, dict] = {}
    sections: list[str] = []
    curves: dict = {}
    for sname, _values, _c in settings:
        base = out / sname if sname else out
        idx = [i for i, r in done.rows.items() if r.get("setting", "") == sname and i in done.pairs]
        if not idx:
            continue
        groups: dict[str, list[int]] = {"": idx}
        for i in idx:
            lab = done.rows[i].get("label", "")
            if lab:
                groups.setdefault(lab, []).append(i)
        for lab, ids in groups.items():
            pairs = pd.concat([done.pairs[i] for i in ids], ignore_index=True)
            tims = [done.timing[i] for i in ids if i in done.timing]
            timing = pd.concat(tims, ignore_index=True) if tims else None
            title = (
                (f"{lab}: " if lab else "all runs: ")
                + f"{len(ids)} run(s)"
                + (f" [{sname}]" if sname else "")
            )
            ev = pooled_evaluation(pairs, timing, title)
            prefix = rf.FLEET_EVAL_PREFIX + (f"_{_slug(lab)}" if lab else "")
            # all runs: tables and figures; a label: its tables (its curve is in the fleet figure)
            written.extend(ev.write(base, prefix=prefix) if not lab else _write_tables(ev, base, prefix))
            key = (f"{sname} " if sname else "") + (lab or "all runs")
            pooled[key] = {"runs": len(ids), **ev.overall}
            curves[key] = ev.by_distance
            sections.append(_pooled_markdown(key, len(ids), ev))
    if curves:
        from roughsense.viz.plots_eval import plot_error_vs_distance

        written.append(plot_error_vs_distance(curves, path=out / rf.FLEET_ERROR_VS_DISTANCE_PNG))
    written.append(
        atomic_write_text(
            out / rf.FLEET_MD, fleet_markdown(table, seconds, interrupted) + "\n".join(sections)
        )
    )
    info = {
        "recordings": [str(p) for p in recordings],
        "settings": [{"name": s, "values": v} for s, v, _ in settings],
        "labels": dict(labels),
        "runs": len(table),
        "status": table["status"].value_counts().to_dict() if len(table) else {},
        "seconds": round(seconds, 3),
        "interrupted": interrupted,
        "pooled": pooled,
    }
    written.append(
        atomic_write_text(out / rf.FLEET_JSON, json.dumps(to_jsonable(info), indent=2, default=str))
    )
    return written


def _write_tables(ev, out: Path, prefix: str) -> list[Path]:
    """The tables of an evaluation (what :meth:`Evaluation.write` writes, less the figures)."""
    from roughsense.io.atomic import atomic_write_text
    from roughsense.io.costmap_file import to_jsonable

    w = []
    for name, df in (
        ("pairs", ev.pairs),
        ("error_vs_distance", ev.by_distance),
        ("bands", ev.bands),
        ("models", ev.models),
        ("timing", ev.timing),
    ):
        w.append(atomic_write_text(out / rf.eval_file(f"{name}.csv", prefix), df.to_csv(index=False)))
    text = json.dumps(to_jsonable(ev.to_dict()), indent=2, default=str)
    w.append(atomic_write_text(out / rf.eval_file("summary.json", prefix), text))
    return w


def _num(v, fmt: str) -> str:
    try:
        return format(float(v), fmt) if v == v and v is not None else ""
    except (TypeError, ValueError):
        return ""


def _pct(v) -> str:
    t = _num(v, "+.0f")
    return f"{t} %" if t else ""


def fleet_markdown(table: pd.DataFrame, seconds: float, interrupted: bool) -> str:
    """The fleet table as Markdown: one row per run, the improvement of each model over V_pc."""
    models = [m for m in MODELS[1:] if f"improvement_{m}_pct" in table]
    head = (
        "| run | label | status | duration [s] | updates | cells known / observed | alpha | beta | e_pc | "
        + " | ".join(models)
        + " | problems | wall [s] | worker |"
    )
    lines = [
        f"# Fleet: {len(table)} run(s) in {seconds:.1f} s"
        + (" (interrupted: the runs not finished are listed as cancelled)" if interrupted else ""),
        "",
        head,
        "|" + "---|" * (12 + len(models)),
    ]
    for r in table.to_dict(orient="records"):
        run = r["run"] + (f" [{r['setting']}]" if r.get("setting") else "")
        status = r["status"] + (f": {r['error']}" if r.get("error") else "")
        cells = (
            f"{int(r['cells_known'])} / {int(r['cells_observed'])}"
            if r.get("cells_known") == r.get("cells_known") and r.get("cells_known") is not None
            else ""
        )
        imps = [_pct(r.get(f"improvement_{m}_pct")) for m in models]
        lines.append(
            f"| {run} | {r.get('label', '')} | {' '.join(status.replace('|', '/').split())} | {_num(r.get('duration_s'), '.1f')} | "
            f"{_num(r.get('updates'), '.0f')} | {cells} | {_num(r.get('alpha'), '.3f')} | {_num(r.get('beta'), '.3f')} | "
            f"{_num(r.get('e_pc'), '.3f')} | "
            + " | ".join(imps)
            + f" | {_num(r.get('n_problems'), '.0f')} | "
            f"{_num(r.get('wall_s'), '.1f')} | {r.get('worker', '')} |"
        )
    lines += [
        "",
        "Model columns: improvement of the mean error over V_pc alone, over the run's (prediction, "
        "observation) pairs (`roughsense evaluate`'s model table); corrected = the published V_corrected.",
        "",
        "",
    ]
    return "\n".join(lines)


def _pooled_markdown(key: str, n_runs: int, ev) -> str:
    o = ev.overall
    lines = [
        f"## Pooled: {key} ({n_runs} run(s), {o['n']} pairs)",
        "",
        "| model | mean error ± sem | improvement over V_pc | short / medium / long | Spearman |",
        "|---|---|---|---|---|",
    ]
    for r in ev.models.to_dict(orient="records"):
        bands = " / ".join(str(r.get(b, "")) for b in ("short", "medium", "long"))
        lines.append(
            f"| {r['label']} | {_num(r['e_mean'], '.3f')} ± {_num(r['e_sem'], '.3f')} | "
            f"{_pct(r['improvement_pct'])} | {bands} | {_num(r.get('spearman'), '.2f')} |"
        )
    return "\n".join(lines) + "\n"


__all__ = [
    "MODELS",
    "RunTask",
    "batch",
    "find_recordings",
    "fleet_markdown",
    "fleet_table",
    "label_of",
    "parse_sweep",
    "pooled_evaluation",
    "read_labels",
    "run_names",
    "run_task",
    "settings_of",
    "write_fleet",
]
