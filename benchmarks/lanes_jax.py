"""Vector lanes for the right-hand side's transcendental work: numba scalar, numpy and JAX (issue 19).

Run from the repository root (not collected by pytest; needs ``pip install 'jax[cpu]'``, which is not a
vehsim dependency)::

    python benchmarks/lanes_jax.py [--lanes 1000,5000,20000] [--json out.json]

``benchmarks/lockstep_rhs.py`` shows that numpy's ufuncs on stacked cars do not make a car's
right-hand side cheaper than the compiled scalar code, and numba has no vector transcendentals on
pip's llvmlite (docs/performance.md). XLA, JAX's compiler, fuses elementwise code into one loop and
vectorises exp, log, tanh and the functions built from them with its own polynomial forms. Whether
that pays is measured here on a **stand-in kernel, not vehsim's laws**: one source text
(:data:`WHEEL`) with the function set the generated right-hand side calls per wheel (the steer's
cos and sin, the slip law's square roots and arctan, the theoretical slip's tan, hypot for the
slip direction, two brush contacts and the digging term, tanh for the snow step's speed fade and
the brake's stick law), four wheels per lane, run

1. by numba, compiled, one lane after the other (what a lane loop is without SVML);
2. by numpy on arrays of lanes (the numpy engine's way);
3. by JAX, ``jit`` with float64 (``jax_enable_x64``), on arrays of lanes.

Printed: ns per lane (4 wheels), ratios to numba, and the largest relative difference of each
against numba (XLA's polynomial forms are not libm's correctly rounded ones: not bit-identical).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from common import machine, write_json  # noqa: E402

#: The stand-in wheel: ``m`` is the array module (numpy for numba and numpy, jax.numpy for JAX).
WHEEL = """
def wheel(vx, vy, r, omega, steer, Fz):
    cos_d, sin_d = m.cos(steer), m.sin(steer)
    vxb, vyb = vx - r * 0.8, vy + r * 1.2
    vxw, vyw = cos_d * vxb + sin_d * vyb, cos_d * vyb - sin_d * vxb
    Rw = 0.3 * omega
    s = m.minimum(m.maximum((Rw - vxw) / m.sqrt(m.maximum(vxw, Rw) ** 2 + 0.01), -1.0), 1.0)
    a = m.arctan(vyw / m.sqrt(vxw * vxw + 0.01))
    sx = -s / (1.0 + s + 1e-3)
    sy = m.tan(a) / (1.0 + s + 1e-3)
    inv = 1.0 / m.maximum(m.hypot(sx, sy), 1e-300)
    cb, sb = sx * inv, sy * inv
    Fx = 0.0 * Fz
    Fy = 0.0 * Fz
    for C, mu in ((12.0, 0.3), (20.0, 0.2)):
        psi = m.minimum(m.hypot(C * sx, C * sy) / (3.0 * mu), 1.0)
        sliding = mu * Fz * psi ** 2 * (3.0 - 2.0 * psi)
        adhesion = Fz * (1.0 - psi) ** 2
        Fx = Fx - cb * sliding - C * sx * adhesion
        Fy = Fy - sb * sliding - C * sy * adhesion
    Fx = Fx - 300.0 * m.tanh(m.maximum(vxw, 0.0) / 0.5)
    psi = m.minimum(m.hypot(sx / 0.3, sy / 0.2), 1.0)
    Fx = Fx - cb * 200.0 * psi * m.sqrt(Fz / 4000.0)
    spin = (100.0 - 0.3 * Fx - 500.0 * m.tanh(omega / 0.1)) / 1.2
    return Fx + Fy + spin
"""


def _wheel(module):
    scope = {"m": module}
    exec(WHEEL, scope)  # noqa: S102 - the benchmark's own source text, one for every engine
    return scope["wheel"]


def _lanes(wheel, V):
    out = 0.0
    for w in range(4):
        out = out + wheel(V[0], V[1], V[2], V[3 + w], V[7] * (1.0 if w < 2 else 0.0), V[8])
    return out


def engines():
    """``name -> (prepare(V) -> args, run(args) -> lanes' values)``."""
    import jax
    import jax.numpy as jnp
    import numba

    jax.config.update("jax_enable_x64", True)
    wheel_nb = numba.njit(_wheel(np))

    @numba.njit
    def lanes_nb(V, out):
        for i in range(V.shape[1]):
            acc = 0.0
            for w in range(4):
                acc += wheel_nb(V[0, i], V[1, i], V[2, i], V[3 + w, i], V[7, i] * (1.0 if w < 2 else 0.0), V[8, i])
            out[i] = acc
        return out

    wheel_np, lanes_jax = _wheel(np), jax.jit(lambda V: _lanes(_wheel(jnp), V))
    return {"numba scalar": (lambda V: (V, np.empty(V.shape[1])), lambda a: lanes_nb(*a)),
            "numpy lanes": (lambda V: V, lambda V: _lanes(wheel_np, V)),
            "jax lanes": (jnp.asarray, lambda V: np.asarray(lanes_jax(V).block_until_ready()))}


def lanes(n: int, found: dict, repeats: int = 7, calls: int = 20, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    V = np.vstack([rng.uniform(10, 20, n), rng.uniform(-1, 1, n), rng.uniform(-0.5, 0.5, n),
                   *[rng.uniform(30, 70, n) for _ in range(4)], rng.uniform(-0.1, 0.1, n), rng.uniform(3000, 5000, n)])
    row, values = {"lanes": n}, {}
    for name, (prepare, run) in found.items():
        args = prepare(V)
        values[name] = run(args)                                    # compile, warm up
        best = np.inf
        for _ in range(repeats):
            start = time.perf_counter()
            for _ in range(calls):
                run(args)
            best = min(best, (time.perf_counter() - start) / calls)
        row[name] = {"ns_per_lane": 1e9 * best / n}
    ref = values["numba scalar"]
    for name in found:
        row[name]["over_numba"] = row[name]["ns_per_lane"] / row["numba scalar"]["ns_per_lane"]
        row[name]["max_rel_difference"] = float(np.max(np.abs(values[name] - ref) / np.maximum(np.abs(ref), 1.0)))
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--lanes", default="1000,5000,20000")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    try:
        import jax
    except ImportError:
        print("lanes_jax.py needs JAX: pip install 'jax[cpu]' (not a vehsim dependency)")
        return 2
    found = engines()
    rows = []
    for n in (int(x) for x in args.lanes.split(",")):
        row = lanes(n, found)
        rows.append(row)
        print(f"{n} lanes: " + "; ".join(f"{name} {row[name]['ns_per_lane']:.0f} ns per lane "
                                         f"({row[name]['over_numba']:.2f}x, max rel diff {row[name]['max_rel_difference']:.1e})"
                                         for name in found), flush=True)
    if args.json:
        write_json(args.json, {"machine": machine(), "jax": jax.__version__, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
