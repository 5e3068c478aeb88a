"""Workflows that combine the layers below: a cost map from a cloud file (:mod:`.mapping`), bag
replay with progress and timing (:mod:`.pipeline`), the paper's evaluation (:mod:`.evaluate`),
normalisation maxima from a run (:mod:`.calibrate`), the simulated demo (:mod:`.demo`) and the
progress bars (:mod:`.progress`). May import core, io and viz, never cli."""

from roughsense.lazy import attach

__getattr__, __dir__, __all__ = attach(
    __name__,
    {
        "MapResult": "roughsense.app.mapping",
        "map_cloud": "roughsense.app.mapping",
        "RunResult": "roughsense.app.pipeline",
        "run_bag": "roughsense.app.pipeline",
        "run_records": "roughsense.app.pipeline",
        "Evaluation": "roughsense.app.evaluate",
        "evaluate": "roughsense.app.evaluate",
        "evaluate_run": "roughsense.app.evaluate",
        "Calibration": "roughsense.app.calibrate",
        "propose_maxima": "roughsense.app.calibrate",
        "demo_config": "roughsense.app.demo",
        "run_demo": "roughsense.app.demo",
    },
)
