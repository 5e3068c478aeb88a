"""Cost of the RLS correction block: one update, and applying the correction to a whole map.

    .venv/bin/python benchmarks/bench_rls.py

The paper reports 234 ± 35 µs for its correction block (update + correcting the map, C++ on one
Jetson Orin core). Printed: µs per update of roughsense.core.rls.Rls (pure-float step), of a plain
numpy-matrix implementation of the same three equations (reference), and µs to correct maps of
several sizes with Rls.predict.
"""

from __future__ import annotations

import time

import numpy as np

from roughsense.config import RlsConfig
from roughsense.core.rls import Rls


def numpy_reference_update(theta, P, v, y, lam=0.995):
    x = np.array([v, 1.0])
    Px = P @ x
    k = Px / max(lam + x @ Px, 1e-6)
    theta = theta + k * (y - x @ theta)
    P = (P - np.outer(k, x @ P)) / lam
    return theta, 0.5 * (P + P.T)


def main(n: int = 100_000) -> None:
    rng = np.random.default_rng(0)
    v = rng.uniform(0, 1, n)
    y = 0.6 * v + 0.1 + rng.normal(0, 0.02, n)
    vl, yl = v.tolist(), y.tolist()

    rls = Rls(RlsConfig())
    t0 = time.perf_counter()
    for a, b in zip(vl, yl):
        rls.update(a, b)
    t_rls = (time.perf_counter() - t0) / n * 1e6

    theta, P = np.array([1.0, 0.0]), 10.0 * np.eye(2)
    m = n // 10
    t0 = time.perf_counter()
    for a, b in zip(vl[:m], yl[:m]):
        theta, P = numpy_reference_update(theta, P, a, b)
    t_np = (time.perf_counter() - t0) / m * 1e6

    print(f"RLS update (roughsense.core.rls, incl. RlsStep record): {t_rls:8.2f} us/update over {n} updates")
    print(
        f"RLS update (plain numpy 2x2 reference):           {t_np:8.2f} us/update  "
        f"(ratio {t_np / t_rls:.1f}x slower)"
    )
    print(f"final alpha={rls.alpha:.4f} beta={rls.beta:.4f} (true 0.6, 0.1); numpy ref alpha={theta[0]:.4f}")
    for side in (20, 200, 1000):  # 5 m window at 0.25 m; a 50 m map; a 250 m map
        layer = rng.uniform(0, 1, (side, side)).astype(np.float32)
        layer[rng.random(layer.shape) < 0.3] = np.nan
        reps = max(3, 20000 // side)
        t0 = time.perf_counter()
        for _ in range(reps):
            rls.predict(layer)
        t = (time.perf_counter() - t0) / reps * 1e6
        print(f"correct a {side}x{side} map (Rls.predict, float32):  {t:10.1f} us")
    print("paper, correction block (C++, Jetson Orin core): 234 +- 35 us")


if __name__ == "__main__":
    main()
