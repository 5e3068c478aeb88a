"""A full run: simulated bag -> online RLS-corrected cost map -> the paper's evaluation.

    python examples/full_run.py [--out DIR]
"""

from _common import out_dir

from roughsense.config import Config
from roughsense.evaluate import evaluate_run
from roughsense.pipeline import run_bag
from roughsense.simulate.run import simulate_run, write_run

out = out_dir(__doc__, "out/example_run")
sim = simulate_run("mine", speed=0.3, seed=1, duration=40.0, lidar_rays=8000, progress=False)
bag = write_run(sim, out / "sim", fmt="ros2-mcap", stationary_seconds=None)["bag"]   # a real ROS 2 bag

res = run_bag(bag, Config(), outdir=out / "run")                      # what `roughsense run` does
print(f"{len(res.estimator.updates)} updates, alpha = {res.estimator.rls.alpha:.2f}, beta = {res.estimator.rls.beta:.2f}")
print(res.timing[["block", "mean_us", "median_us"]].to_string(index=False))

ev = evaluate_run(out / "run")                                        # what `roughsense evaluate` does
ev.write(out / "run")
o = ev.overall
print(f"mean error V_pc {o['e_pc_mean']:.3f} -> V_corrected {o['e_corrected_mean']:.3f} ({o['improvement_pct']:+.0f} %)")
