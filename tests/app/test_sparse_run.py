"""A run whose global cost map is block-sparse (issue 14 item 2) writes the tiles folder the map
command writes (``run_costmap.tiles``) with the usual logs; ``export`` and ``evaluate`` read the
run folder, the cells table and the summary count the same cells as the dense run of the same
records."""

from __future__ import annotations

import json

import numpy as np
import pytest

import roughsense.core.estimator as estimator
from roughsense.app.pipeline import run_records
from roughsense.cli import main
from roughsense.config import Config
from roughsense.io.costmap_source import load_costmap_source
from tests.synth import make_run


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    recs = make_run(seed=1, length=26.0, speed=1.0)
    d = tmp_path_factory.mktemp("sparse_run")
    dense = run_records(recs, Config())
    dense.write(d / "dense")
    mp = pytest.MonkeyPatch()
    mp.setattr(estimator, "MAX_DENSE_MAP_CELLS", 0)
    try:
        sparse = run_records(recs, Config())
        sparse.write(d / "sparse")
    finally:
        mp.undo()
    assert sparse.estimator.sparse and not dense.estimator.sparse
    return d


def test_folder_and_summary(folders):
    sp, de = folders / "sparse", folders / "dense"
    assert (sp / "run_costmap.tiles" / "index.json").is_file() and not (sp / "costmap.npz").exists()
    s, t = json.loads((sp / "summary.json").read_text()), json.loads((de / "summary.json").read_text())
    assert "run_costmap.tiles" in s["files"] and "maps.png" in s["files"]
    for k in ("updates", "cells_known", "cells_observed", "alpha", "beta"):
        assert s[k] == t[k], k
    assert (sp / "cells.csv").read_text() != "" and len((sp / "cells.csv").read_text().splitlines()) == len(
        (de / "cells.csv").read_text().splitlines()
    )


def test_view_source_export_and_evaluate(folders):
    sp, de = folders / "sparse", folders / "dense"
    with pytest.warns(UserWarning):  # the region of the known cells is read, the rest said
        src = load_costmap_source(sp)
    ref = load_costmap_source(de).costmap
    cm = src.costmap
    both = ref.known_geometry()
    a, b = ref.crop(both), cm.crop(both) if cm.geometry.contains_grid(both) else None
    assert b is not None
    for n in ("v_pc", "v_corrected", "v_imu"):
        assert np.array_equal(a[n], b[n], equal_nan=True), n
    assert main(["-q", "export", str(sp), "-f", "nav2", "-o", str(folders / "nav2")]) == 0
    assert (folders / "nav2.pgm").is_file()
    assert main(["-q", "evaluate", str(sp)]) == 0
    assert (sp / "eval_summary.json").is_file()
