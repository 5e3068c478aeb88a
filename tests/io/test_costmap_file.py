"""The lossless cost-map file (roughsense.io.costmap_file): exact round trip, foreign files
rejected with the file named, atomic writes."""

import numpy as np
import pytest

from roughsense.errors import InputFileError
from roughsense.io.costmap_file import load_costmap, save_costmap, to_jsonable
from tests.core.test_costmap import make_map


def test_npz_round_trip_lossless(tmp_path):
    cm = make_map()
    p = save_costmap(cm, tmp_path / "a.npz")
    back = load_costmap(p)
    assert back.geometry == cm.geometry
    assert back.names == cm.names
    for n in cm.names:
        assert back[n].dtype == np.float32
        np.testing.assert_array_equal(back[n], cm[n])  # NaN in the same places too
    assert back.meta == cm.meta


def test_old_files_read_and_new_ones_are_plain_deflated_npz(tmp_path):
    """Files of the previous writer (numpy.savez_compressed, zlib level 6) load the same; the new
    ones are deflated members numpy.load reads."""
    import json
    import zipfile

    from roughsense.io.costmap_file import FORMAT_VERSION

    cm = make_map()
    header = {
        "format": "roughsense-costmap",
        "version": FORMAT_VERSION,
        "geometry": cm.geometry.to_dict(),
        "layers": cm.names,
        "meta": cm.meta,
    }
    old = tmp_path / "old.npz"
    np.savez_compressed(old, header=np.array(json.dumps(header)), **{f"layer__{n}": cm[n] for n in cm.names})
    new = save_costmap(cm, tmp_path / "new.npz")
    a, b = load_costmap(old), load_costmap(new)
    assert a.geometry == b.geometry and a.names == b.names and a.meta == b.meta
    for n in cm.names:
        np.testing.assert_array_equal(a[n], b[n])
    with zipfile.ZipFile(new) as zf:
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_DEFLATED}
        assert sorted(zf.namelist()) == sorted(["header.npy"] + [f"layer__{n}.npy" for n in cm.names])
    with np.load(new, allow_pickle=False) as z:
        np.testing.assert_array_equal(z["layer__v_pc"], cm["v_pc"])


def test_load_rejects_foreign_files(tmp_path):
    with pytest.raises(InputFileError, match="does not exist"):
        load_costmap(tmp_path / "none.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(InputFileError, match="not a readable"):
        load_costmap(bad)
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(InputFileError):
        load_costmap(other)


def test_atomic_save_keeps_old_file_on_failure(tmp_path, monkeypatch):
    cm = make_map()
    p = save_costmap(cm, tmp_path / "a.npz")
    before = p.read_bytes()

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(np.lib.format, "write_array", boom)
    with pytest.raises(RuntimeError):
        save_costmap(cm, p)
    assert p.read_bytes() == before
    assert [f.name for f in tmp_path.iterdir()] == ["a.npz"]


def test_suffix_added_and_meta_made_jsonable(tmp_path):
    cm = make_map()
    cm.meta.update({"n": np.int64(3), "xy": np.array([0.5, 1.5]), "t": (1, 2)})
    p = save_costmap(cm, tmp_path / "b")
    assert p.name == "b.npz"
    assert load_costmap(p).meta == {
        "source": "unit",
        "pose": [1.0, 2.0, 0.0],
        "n": 3,
        "xy": [0.5, 1.5],
        "t": [1, 2],
    }
    assert to_jsonable({1: np.float32(0.25)}) == {"1": 0.25}
