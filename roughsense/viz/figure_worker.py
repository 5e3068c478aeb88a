"""A process that draws a run's figures (``python -m roughsense.viz.figure_worker``).

``roughsense run`` starts it before the replay (:mod:`roughsense.app.figure_process`): while the
replay runs on one core, this process imports matplotlib, pandas and the figure modules (~1.5 s
of CPU) on the other; after the replay it draws the figures while the run writes its tables,
maps and meshes. Protocol: one pickled list of jobs ``(name, args, kwargs)`` on stdin (up to
EOF; an empty stdin means "not needed": it exits), one pickled list of results on stdout, each
``("ok", path)`` or ``("error", "Type: message")`` (the caller draws a failed job itself, so the
error surfaces as it would without this process). SIGINT is ignored: a Ctrl-C stops the replay,
whose partial outputs still need their figures.
"""

from __future__ import annotations

import pickle
import signal
import sys


def _jobs() -> dict:
    from roughsense.viz.correction import plot_correction
    from roughsense.viz.maps import plot_rls, plot_run_maps

    return {"run_maps": plot_run_maps, "correction": plot_correction, "rls": plot_rls}


def main() -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from roughsense.viz.figures import pyplot

    pyplot()
    funcs = _jobs()
    import pandas  # noqa: F401 - the rls figure's table unpickles into it

    data = sys.stdin.buffer.read()
    if not data:
        return 0
    results = []
    for name, args, kwargs in pickle.loads(data):
        try:
            results.append(("ok", str(funcs[name](*args, **kwargs))))
        except Exception as e:  # noqa: BLE001 - reported; the caller draws this one itself
            results.append(("error", f"{type(e).__name__}: {e}"))
    try:
        sys.stdout.buffer.write(pickle.dumps(results))
        sys.stdout.buffer.flush()
    except BrokenPipeError:  # the caller gave up waiting
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
