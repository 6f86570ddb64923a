"""The oracle: a likelihood-ratio test within the TRUE model family, with the noise known.

The oracle knows everything vehsim does not: the truth's own physics (pressure distribution,
snow-braking curve, ...), the shape of the hidden effect, and the noise process (white std and
the slow oscillation's amplitude and frequency per sweep). It fits, with our own generator's
model and generalised least squares,

* H0: the true base family, its contacts' mu, C_x, C_y free;
* H1: H0 + ``k`` times the effect's force (the effect's shape known, its size ``k >= 0`` free),

and rejects H0 when ``Lambda = RSS0_w - RSS1_w > chi2_1(1 - alpha)``, ``RSS_w = r^T Sigma^-1 r``.
The noise covariance per sweep is ``w^2 I + A^2 / 2 (c c^T + s s^T)`` (a sinusoid of random
phase, ``c_i = cos(omega i)``, ``s_i = sin(omega i)``). With one parameter of known shape this is
the most powerful test of "this effect is present" there is (Neyman-Pearson, locally); its
power is the statistical limit any diagnosis can reach on the file. ``alpha`` is vehsim's family
level, 0.01 over its number of candidates (Bonferroni).

The analytic power ``P(chi2_1(lambda) > crit)`` uses the non-centrality ``lambda``, Lambda on
the noise-free data.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy import linalg, optimize, stats


ORACLE_NODES = 100
BOUNDS = {"mu": (0.01, 1.5), "C": (0.1, 60.0)}


def whitener(sweep_noise, n):
    """Block-diagonal ``L^-1`` (as a list of (rows, matrix)) with ``L L^T = Sigma`` per sweep."""
    blocks = []
    for start, stop, white, slow, omega in sweep_noise:
        i = np.arange(stop - start)
        c, s = np.cos(omega * i), np.sin(omega * i)
        cov = white**2 * np.eye(i.size) + 0.5 * slow**2 * (np.outer(c, c) + np.outer(s, s))
        L = linalg.cholesky(cov, lower=True)
        blocks.append((slice(start, stop), linalg.solve_triangular(L, np.eye(i.size), lower=True)))
    return blocks


def _whiten(r, blocks):
    return np.concatenate([W @ r[sl] for sl, W in blocks])


class OracleModel:
    """The compared force of the truth family as a function of a parameter vector."""

    def __init__(self, truth, rows):
        self.truth = truth
        self.s, self.alpha = rows["slip_ratio"], np.deg2rad(rows["slip_angle_deg"])
        self.Fz, self.vx = rows["Fz_N"], rows["vx_mps"]
        self.lon = rows["test"] == "longitudinal"
        self.double = truth.base == "double"
        #: 100 nodes along the patch (the truth uses 400): 0.05 N from the closed form, 1e-3 of the noise
        r = replace(truth.rubber, nodes=ORACLE_NODES)
        sn = replace(truth.snow, nodes=ORACLE_NODES) if truth.snow is not None else None
        self.rubber0, self.snow0 = r, sn
        self._fixed = {}
        self.x_base = [r.mu, r.Cx, r.Cy] + ([sn.mu, sn.Cx, sn.Cy] if self.double else [])

    def _brushes(self, x):
        rubber = replace(self.rubber0, mu=x[0], Cx=x[1], Cy=x[2])
        snow = replace(self.snow0, mu=x[3], Cx=x[4], Cy=x[5]) if self.double else None
        return rubber, snow

    def compared(self, fx, fy):
        return np.where(self.lon, fx, fy)

    def predict(self, x, effect=None):
        nb = len(self.x_base)
        rubber, snow = self._brushes(x[:nb])
        fx, fy = self.truth.base_forces(self.s, self.alpha, self.Fz, rubber, snow)
        out = self.compared(fx, fy)
        if effect is not None:
            out = out + x[nb] * self.effect_force(effect, rubber)
        return out

    def effect_force(self, effect, rubber):
        """Compared force of ``effect`` at strength 1; only digging depends on the fitted contacts."""
        if effect != "digging" and effect in self._fixed:
            return self._fixed[effect]
        ex, ey = self.truth.effect_forces(self.s, self.alpha, self.Fz, self.vx, effect, rubber)
        out = self.compared(ex, ey)
        if effect != "digging":
            self._fixed[effect] = out
        return out

    def bounds(self, effect):
        lo = [BOUNDS["mu"][0], BOUNDS["C"][0], BOUNDS["C"][0]] * (2 if self.double else 1)
        hi = [BOUNDS["mu"][1], BOUNDS["C"][1], BOUNDS["C"][1]] * (2 if self.double else 1)
        if effect is not None:
            lo, hi = lo + [0.0], hi + [10.0]
        return np.array(lo), np.array(hi)


def gls_fit(model: OracleModel, y, blocks, effect=None, x0=None):
    """Weighted RSS ``r^T Sigma^-1 r`` at the GLS optimum of H0 (``effect`` None) or H1, and x."""
    lo, hi = model.bounds(effect)
    if x0 is None:
        x0 = list(model.x_base) + ([0.5] if effect is not None else [])
    x0 = np.clip(np.asarray(x0, float), lo + 1e-9, hi - 1e-9)
    res = optimize.least_squares(lambda x: _whiten(y - model.predict(x, effect), blocks), x0, bounds=(lo, hi),
                                 x_scale="jac", diff_step=1e-5, xtol=1e-8, ftol=1e-9, gtol=1e-8, max_nfev=200)
    return float(2 * res.cost), res.x


def oracle_test(truth, rows, y, sweep_noise, effects, alpha, strength_guess=None):
    """Lambda and the decision for each effect family in ``effects`` on the measured force ``y``."""
    model = OracleModel(truth, rows)
    blocks = whitener(sweep_noise, len(y))
    rss0, x0 = gls_fit(model, y, blocks)
    crit = float(stats.chi2.isf(alpha, 1))
    out = {}
    for eff in effects:
        # one start: the H0 optimum with the effect at the strength used (controls: 0.1 of the reference)
        rss1 = gls_fit(model, y, blocks, eff, list(x0) + [strength_guess or 0.1])[0]
        lam = max(rss0 - rss1, 0.0)
        out[eff] = {"Lambda": lam, "reject": bool(lam > crit)}
    return out, crit


def noncentrality(truth, rows, clean, sweep_noise):
    """``lambda``: Lambda of the true effect on the noise-free force (H1 fits it exactly)."""
    model = OracleModel(truth, rows)
    blocks = whitener(sweep_noise, len(clean))
    rss0, _ = gls_fit(model, clean, blocks)
    return rss0


def analytic_power(lam, crit):
    return float(stats.ncx2.sf(crit, 1, max(lam, 1e-12)))
