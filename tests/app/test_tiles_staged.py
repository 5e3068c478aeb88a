"""A tiled map is staged (found by fuzz/redteam.py): the earlier ``<stem>_costmap.tiles`` folder
was removed before the new tiles were made, so a tiled run that failed (here: --workers 0, refused
once the run had started) lost the earlier map and left an empty folder. Now the tiles are written
into a hidden staging folder that replaces the earlier one only once complete."""

from __future__ import annotations

import pytest

from roughsense.app.tiles import map_tiled
from roughsense.errors import ArgumentError
from roughsense.io.clouds import write_cloud
from tests.conftest import noisy_plane


def test_failed_tiled_run_keeps_the_earlier_tiled_map(tmp_path):
    cloud = write_cloud(tmp_path / "site.ply", noisy_plane(20, 4.0, 0.01, seed=5))
    out = tmp_path / "out"
    earlier = out / "site_costmap.tiles"
    earlier.mkdir(parents=True)
    (earlier / "index.json").write_text('{"earlier": true}')
    with pytest.raises(ArgumentError, match="--workers 0"):
        map_tiled(cloud, tile_size=2.0, workers=0, outdir=out)
    assert (earlier / "index.json").read_text() == '{"earlier": true}'
    assert sorted(p.name for p in out.iterdir()) == ["site_costmap.tiles"]  # no staging left
