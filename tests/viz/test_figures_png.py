"""PNG figures drawn once (roughsense.viz.figures): the same picture and size as matplotlib's
``bbox_inches="tight"`` (which draws twice), the fallback for content beyond the canvas."""

import io

import numpy as np
from PIL import Image

from roughsense.viz.figures import DPI, figure_png, pyplot, render_cropped, save_figure


def _figure():
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5, 3))
    x = np.linspace(0, 1, 50)
    ax.plot(x, x**2, color="crimson", lw=2)
    ax.imshow(np.arange(12.0).reshape(3, 4), extent=(0, 1, 0, 1), alpha=0.5)
    ax.set_title("a title\nof two lines")
    ax.set_xlabel("x [m]")
    fig.colorbar(ax.images[0], ax=ax)
    return fig


def _tight_reference(fig) -> np.ndarray:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    return np.asarray(Image.open(buf).convert("RGB")).astype(int)


def test_one_draw_gives_the_tight_picture():
    ref = _tight_reference(_figure())
    img = np.asarray(Image.open(io.BytesIO(figure_png(_figure()))).convert("RGB")).astype(int)
    assert abs(img.shape[0] - ref.shape[0]) <= 1 and abs(img.shape[1] - ref.shape[1]) <= 1
    h, w = min(img.shape[0], ref.shape[0]), min(img.shape[1], ref.shape[1])
    diff = np.abs(img[:h, :w] - ref[:h, :w]).max(axis=2)
    assert (diff > 96).mean() < 0.01  # only antialiased edges move (a sub-pixel shift)
    # the ink is the same: dark pixels (text, frame) and the crimson curve
    for mask in (lambda a: a.sum(axis=2) < 200, lambda a: (a[..., 0] > 180) & (a[..., 1] < 60)):
        n_ref, n_img = mask(ref).sum(), mask(img).sum()
        assert n_ref > 100 and abs(n_img - n_ref) < 0.05 * n_ref


def test_content_beyond_the_canvas_falls_back_to_savefig(tmp_path):
    fig = _figure()
    fig.text(1.3, 0.5, "outside", fontsize=20)  # beyond the right edge
    assert render_cropped(fig) is None
    fig = _figure()
    fig.text(1.3, 0.5, "outside", fontsize=20)
    p = save_figure(fig, tmp_path / "f.png")
    w = Image.open(p).size[0]
    assert w > 5 * DPI  # the canvas grew to hold the text, as bbox_inches="tight" does


def test_opaque_figures_are_rgb_pngs_and_other_formats_still_save(tmp_path):
    fig, ax = pyplot().subplots()
    ax.plot([0, 1], [1, 0])
    p = save_figure(fig, tmp_path / "f.png")
    im = Image.open(p)
    assert im.format == "PNG" and im.mode == "RGB"
    assert save_figure(_figure(), tmp_path / "f.pdf").read_bytes()[:5] == b"%PDF-"


def test_preload_on_a_thread_then_figures_as_usual(tmp_path):
    """preload() imports matplotlib on a thread; pyplot() waits for it, so a figure drawn right
    away (while the thread may still be warming up) is the same as without it."""
    import subprocess
    import sys

    code = f"""
import sys, threading
from roughsense.viz import figures
figures.preload(); figures.preload()
assert [t.name for t in threading.enumerate()].count("roughsense-preload-matplotlib") <= 1
fig, ax = figures.pyplot().subplots()
ax.plot([0, 1], [1, 0])
figures.save_figure(fig, {str(tmp_path / "p.png")!r})
print(figures._preload.is_alive(), "matplotlib.pyplot" in sys.modules)
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.split() == ["False", "True"]
    assert Image.open(tmp_path / "p.png").size[0] > 400
