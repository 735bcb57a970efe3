"""Per-pad stiffness map by Gauss-Newton on the coupled model (DESIGN.md section 9).

The measured response y (rail displacement or wheel-rail force under the wheels) is compared
with the coupled simulation Z(t | k) of the known vehicle, speed and irregularity on a line
whose pads have the stiffness map k. The irregularity-only response Z(t | Omega) is the
simulation with uniform pads; every residual y - Z(t | k) is thus free of the irregularity's
own dynamics, which the model carries.

Unknowns: theta_j = ln k_j for every pad that some wheel passes during the record.

Jacobian. A pad's stiffness changes the response under a wheel only while that wheel (or the
other wheel of its bogie, through the rail) is within a few metres of it; measured on this model
the influence of one pad lies within xi = x_wheel - x_pad in [-3, 10] m (bending of the rail
ahead, the passing wheel's dynamics behind). So pads ``n_colours`` apart (more than 13 m) never
act on the same record: one batch of ``n_colours`` simulations, each with every
``n_colours``-th pad scaled by exp(delta), gives the whole finite-difference Jacobian of the
coupled model (a coloured Jacobian); a record is attributed to the one perturbed pad of its
colour whose xi lies in the window.

Far field. The window is where a pad's own influence lies, not a bound on the model: a pad
changes the wheelsets' lateral motion a little (through the contact geometry), the vehicle
carries that change for a hundred metres and more, and where the vertical force is sensitive to
the lateral position the far pads' changes add up. On the 500 m force map of the section 4.2
line a single pad at 100 m still moved the force of wheelset 4 at 285 m by 9 N per 0.05 in ln k,
and the colour of the 39 pads that included 210.15 m changed the force in that pad's window by
up to 376 N beyond the pad's own change (one-pad differences at the map); in such records the
coloured difference is not one pad's column, and the fit drifted (4-20 % low, errors of 14-73
posterior sd at 207-214 m). Each record has one colour with no pad in its window (the colours
span 13.65 m, the window 13 m): that colour's difference is far field only and measures the
attribution's error. Records where its RMS exceeds ``far_field_limit`` of the attributed
colours' RMS (the largest ratio within ``far_field_span`` pad spacings of the record) are left
out of the fit, from the iteration that finds them on.

Step. Levenberg-Marquardt-damped Gauss-Newton with a weak Gaussian prior on theta (centre the
configuration's value, standard deviation ``prior_sd``), per-variable noise sigma given or
estimated from the residual. With ``damping_change`` > 1 the damping adapts (Marquardt 1963):
divided by it after an iterate that fitted better, multiplied after one that fitted worse (which
is then retried once from the best iterate). The pads keep a fixed damping (adapting it made
the 40 m pad map of the speed benchmark worse: 2.0 % RMSE against 0.9 %, the steps no longer
settling in 6 iterations). The CAM adapts it: a fixed damping holds back the directions of
J'WJ with small eigenvalues, which for the CAM (seen through the stiff slab) are many, so the
map stopped short of the data there (noise-free 30 m case: 5.7 % RMSE and CV -4 % fixed,
1.4 % and +1.5 % adaptive). The posterior covariance (J' W J + P^-1)^-1 at the last iterate
is the map's uncertainty; its likelihood part (J' W J)^-1 feeds the hierarchical step.

Before the map, a one-parameter fit of the uniform level (two simulations per step) brings the
starting point to the line's average stiffness.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vtcd.errors import VtcdError
from vtcd.estimation.measured import VARIABLES, Measured, on_records

WINDOW = (-3.0, 10.0)   # m: influence window of one pad in xi = x_wheel - x_pad (see module doc)


@dataclass
class MapSettings:
    delta: float = 0.05          # ln-stiffness perturbation of the finite differences
    max_iter: int = 8            # 6 left the 80 m force map of a log-normal CV 0.33 case
    #                              at 1.33 x the noise (blind checks, results.md)
    tol: float = 1.0             # last step: every ln-k step below tol posterior sd
    prior_sd: float = 1.0        # weak prior on ln k around the configuration's value
    edge_sd: float = 0.2         # prior on ln k of the pads no wheel passes (nuisance)
    max_step: float = 0.5        # largest ln-k change per iteration
    damping: float = 1e-2        # Levenberg-Marquardt factor on diag(J'WJ + P^-1), first step
    damping_change: float = 1.0  # > 1: the factor is divided by this after an iterate that
    max_damping: float = 1e2     # fitted better, multiplied after one that fitted worse
    level_iter: int = 4
    window: tuple[float, float] = WINDOW
    edge_margin: float = 3.0     # m: pads within this of the passed stretch's ends are fitted
    #                              but not reported (the rail ahead acts up to 3 m, WINDOW)
    far_field_limit: float = 0.3  # records whose far-field (unattributed) difference exceeds
    #                               this fraction of the attributed ones are left out; inf: none
    far_field_span: float = 1.0  # pad spacings: a record's ratio is the largest within this
    #                              of it (so that it has seen at least two free colours)


@dataclass
class PadMap:
    pad_x: np.ndarray            # (n,) m, user coordinates, only the pads the data see
    pad_index: np.ndarray        # (n,) indices into the line's pads
    log_k: np.ndarray            # (n,) posterior mean of ln k
    cov: np.ndarray              # (n, n) posterior covariance of ln k
    cov_likelihood: np.ndarray   # (n, n) (J' W J)^-1: the map's noise covariance, no prior
    sigma: dict[str, float]      # noise standard deviation per variable (SI)
    n_simulations: int
    iterations: int
    history: list = field(default_factory=list)
    baseline: dict = field(default_factory=dict)   # Z(t | Omega) per channel (uniform pads)
    fitted: dict = field(default_factory=dict)     # Z(t | k) per channel, last iterate
    measured: dict = field(default_factory=dict)
    full_log_k: np.ndarray | None = None           # ln k on every line pad (others: start)
    information: tuple | None = None   # (H, b): the reported pads' likelihood in ln k in
    #                                    information form, exp(-u'Hu/2 + u'b), the other pads
    #                                    integrated out (``reported_information``)
    fit_rows: np.ndarray | None = None  # (channels x records,) bool: the rows fitted (False:
    #                                     left out by the far-field check)

    @property
    def stiffness(self) -> np.ndarray:
        return np.exp(self.log_k)

    @property
    def stiffness_std(self) -> np.ndarray:
        """Delta-method standard deviation of k (N/m)."""
        return np.exp(self.log_k) * np.sqrt(np.diag(self.cov))

    def stiffness_information(self):
        """The likelihood's (H, b) in N/m, by the delta method about the map with the map's
        root mean square s (as ``estimate_theta`` converts the covariance): u = ln k is
        replaced by log_k + (k - k_map) / s."""
        H, b = self.information
        k = self.stiffness
        s = float(np.sqrt(np.mean(k**2)))
        Hk = H / s**2
        return Hk, Hk @ k + (b - H @ self.log_k) / s


class _Cache:
    """Finished simulations on disk, keyed by their inputs, so a restarted estimate reuses them."""

    def __init__(self, folder: Path | None, tag: str):
        self.folder = Path(folder) if folder is not None else None
        self.tag = tag
        if self.folder is not None:
            self.folder.mkdir(parents=True, exist_ok=True)

    def _path(self, values: np.ndarray) -> Path | None:
        if self.folder is None:
            return None
        h = hashlib.sha1(self.tag.encode() + np.ascontiguousarray(values).tobytes()).hexdigest()
        return self.folder / f"sim-{h[:20]}.npz"

    def get(self, values):
        p = self._path(values)
        if p is not None and p.is_file():
            with np.load(p) as z:
                return {k: z[k] for k in z.files}
        return None

    def put(self, values, arrays):
        p = self._path(values)
        if p is not None:
            tmp = p.with_suffix(".tmp.npz")
            np.savez(tmp, **arrays)
            tmp.replace(p)


def under_wheel_channels(ds) -> dict[str, np.ndarray]:
    """Every under-wheel channel of a batch, (S, n_records) float32, by channel name."""
    got = {}
    for var in VARIABLES:
        arr = ds[var].transpose("sample", "time", "wheelset", "side").values
        for wi, w in enumerate(ds["wheelset"].values):
            for si, side in enumerate(ds["side"].values):
                got[f"{var}_w{int(w)}_{side}"] = np.asarray(arr[:, :, wi, si], dtype=np.float32)
    return got


class MapProblem:
    """Measured channels on the simulation's records, and the batched forward model."""

    def __init__(self, forward, key: str, measured: Measured, sigma=None,
                 settings: MapSettings | None = None, cache_dir=None, progress=None):
        settings = settings or MapSettings()
        self.fw, self.key, self.settings = forward, key, settings
        self.channels = measured.channels
        self.variables = sorted({c.variable for c in self.channels})
        self.x_rec = forward.record_x()
        vals, self.mask = on_records(measured, self.x_rec, forward.length, forward.pad_spacing)
        self.y = {n: v[self.mask] for n, v in vals.items()}
        self.sigma_given = _sigma_per_variable(sigma, self.variables)
        self.k0 = forward.nominal(key)
        self.pad_x_all = forward.pad_x
        self.wheel_x = forward.wheel_x
        self.active, self.colours = self._colouring()
        self._attribution = {}  # wheelset -> its records' pads per colour (``_attributed``)
        self.n_sims = 0
        self.cache = _Cache(cache_dir, f"{forward.cache_key}|{key}")
        self.show_bar = progress is not None      # the simulations' own bar with its ETA
        self.progress = progress or (lambda msg: None)

    # -------------------------------------------------------------- structure
    def _colouring(self):
        lo, hi = self.settings.window
        xr = self.x_rec[self.mask]
        # only the measured wheelsets see pads: with a subset of channels (e.g. wheelset 1
        # alone) the pads that only the other wheelsets pass are not in the problem at all
        wheels = self.wheel_x[sorted({c.wheelset - 1 for c in self.channels})]
        px = self.pad_x_all
        active = np.zeros(px.size, bool)
        passed_all = np.zeros(px.size, bool)
        inner_all = np.zeros(px.size, bool)
        m = self.settings.edge_margin
        for w in wheels:
            active |= (px >= xr.min() + w - hi) & (px <= xr.max() + w - lo)
            passed_all |= (px >= xr.min() + w - 1e-9) & (px <= xr.max() + w + 1e-9)
            inner_all |= (px >= xr.min() + w + m - 1e-9) & (px <= xr.max() + w - m + 1e-9)
        idx = np.flatnonzero(active)
        if idx.size == 0:
            raise VtcdError("no pad lies under the measured stretch; check x and line.length")
        # pads some measured wheel runs over during the record; the others act only through
        # the rail's bending near the record's ends and are nuisance parameters
        self.passed = passed_all[idx]
        # reported: passed pads that a measured wheel also approaches and leaves within the
        # record; the first and last few are seen from one side only (ahead of the record's
        # first wheel position or behind its last), where the fit is weakly determined and
        # nonlinear (on a 40 m log-normal case their errors were 4-8 posterior sd)
        self.reported = inner_all[idx] & self.passed
        if not np.any(self.reported):
            raise VtcdError(f"the record covers {xr.max() - xr.min():.3g} m: too short to map "
                            f"any pad (each end's {m:g} m are seen from one side only)")
        n_col = int(np.ceil((hi - lo) / self.fw.pad_spacing - 1e-9)) + 1
        return idx, n_col

    def _simulate(self, log_k_line: np.ndarray) -> dict[str, np.ndarray]:
        """Channels (S, n_records_in_mask) for a batch of ln-k lines (S, n_pads); every
        under-wheel channel of the batch is kept on disk for a restart or another selection."""
        values = np.exp(log_k_line)
        got = self.cache.get(values)
        if got is None:
            t0 = time.perf_counter()
            ds = self.fw.simulate(self.key, values, progress=self.show_bar)
            if np.any(ds["run_status"].values != 0):
                raise VtcdError("a simulation of the estimate diverged; the measured record may "
                                "not fit the configuration (speed, vehicle, irregularity)")
            got = under_wheel_channels(ds)
            self.cache.put(values, got)
            self.progress(f"  {values.shape[0]} simulations in {time.perf_counter() - t0:.1f} s")
        self.n_sims += values.shape[0]
        return {c.name: np.asarray(got[c.name], dtype=float)[:, self.mask]
                for c in self.channels}

    def _attributed(self, wheelset: int):
        """Per colour, the pad of that colour whose xi = pos - x_pad lies in the window of
        each recorded position pos of wheelset ``wheelset`` (1-4): (pad index (colours, n), in
        window (colours, n)). The records, the pads and their colours are fixed for the
        problem, so each wheelset's attribution is worked out once."""
        cached = self._attribution.get(wheelset)
        if cached is not None:
            return cached
        pos = self.x_rec[self.mask] + self.wheel_x[wheelset - 1]
        lo, hi = self.settings.window
        px = self.pad_x_all
        pad = np.zeros((self.colours, pos.size), int)
        ok = np.zeros((self.colours, pos.size), bool)
        for c in range(self.colours):
            pads = self.active[self.active % self.colours == c]
            if pads.size == 0:
                continue
            k = np.searchsorted(px[pads], pos - lo, side="right") - 1
            j = pads[np.clip(k, 0, None)]
            xi = pos - px[j]
            pad[c], ok[c] = j, (k >= 0) & (xi >= lo) & (xi <= hi)
        self._attribution[wheelset] = (pad, ok)
        return pad, ok

    def jacobian(self, sims: dict, log_k_line: np.ndarray):
        """Sparse d y / d ln k (rows: channels x records, columns: active pads) from a batch
        whose sample 0 is the base and sample 1 + c has colour c scaled by exp(delta)."""
        import scipy.sparse as sp

        col_of = -np.ones(self.pad_x_all.size, int)
        col_of[self.active] = np.arange(self.active.size)
        xr = self.x_rec[self.mask]
        n_r = xr.size
        rows, cols, vals = [], [], []
        for ci, ch in enumerate(self.channels):
            base = sims[ch.name][0]
            pad, ok = self._attributed(ch.wheelset)
            for c in range(self.colours):
                r = np.flatnonzero(ok[c])
                d = (sims[ch.name][1 + c][r] - base[r]) / self.settings.delta
                rows.append(ci * n_r + r)
                cols.append(col_of[pad[c, r]])
                vals.append(d)
        rows, cols, vals = (np.concatenate(a) for a in (rows, cols, vals))
        return sp.csr_matrix((vals, (rows, cols)), shape=(len(self.channels) * n_r,
                                                          self.active.size))

    def far_field_ratio(self, sims: dict) -> np.ndarray:
        """Per row (channels x records): RMS of the coloured differences of the colours with
        no pad in the record's window (far field only, which the Jacobian leaves out) over
        the RMS of the attributed ones, the largest within ``far_field_span`` of the record
        (one colour is free at a record, a different one a pad spacing on)."""
        from scipy.ndimage import maximum_filter1d

        xr = self.x_rec[self.mask]
        step = float(np.median(np.diff(xr))) if xr.size > 1 else 1.0
        span = self.settings.far_field_span * self.fw.pad_spacing
        size = 2 * int(round(span / step)) + 1
        out = []
        for ch in self.channels:
            d = np.asarray([sims[ch.name][1 + c] - sims[ch.name][0]
                            for c in range(self.colours)])
            _, ok = self._attributed(ch.wheelset)
            # a colour without active pads changes nothing and is no sample of the far field
            free = ~ok & self._colour_used()[:, None]
            n_in, n_out = ok.sum(0), free.sum(0)
            att = np.sqrt(np.sum(np.where(ok, d, 0.0) ** 2, 0) / np.maximum(n_in, 1))
            far = np.sqrt(np.sum(np.where(free, d, 0.0) ** 2, 0) / np.maximum(n_out, 1))
            # a record with no attributed change at all is judged against the channel's own
            # typical attributed change
            floor = 0.1 * float(np.median(att)) if np.any(att > 0) else 1.0
            ratio = np.where(n_out > 0, far / np.maximum(att, max(floor, 1e-300)), 0.0)
            out.append(maximum_filter1d(ratio, size, mode="nearest"))
        return np.concatenate(out)

    def _colour_used(self) -> np.ndarray:
        return np.isin(np.arange(self.colours), self.active % self.colours)

    def batch(self, log_k_line: np.ndarray) -> np.ndarray:
        """Base line plus one line per colour with that colour's active pads perturbed."""
        out = np.repeat(log_k_line[None], 1 + self.colours, axis=0)
        for c in range(self.colours):
            pads = self.active[self.active % self.colours == c]
            out[1 + c, pads] += self.settings.delta
        return out

    def residual(self, sims: dict, sample: int = 0) -> np.ndarray:
        return np.concatenate([self.y[c.name] - sims[c.name][sample] for c in self.channels])

    def row_variable(self) -> np.ndarray:
        n_r = int(self.mask.sum())
        return np.repeat([self.variables.index(c.variable) for c in self.channels], n_r)


def _sigma_per_variable(sigma, variables):
    if sigma is None:
        return None
    if isinstance(sigma, dict):
        missing = [v for v in variables if v not in sigma]
        if missing:
            raise VtcdError(f"noise sigma missing for {', '.join(missing)}")
        return {v: float(sigma[v]) for v in variables}
    if len(variables) > 1:
        raise VtcdError("one --noise value for channels of different units; measure one "
                        "variable at a time or give sigma per variable")
    if not float(sigma) > 0:
        raise VtcdError(f"--noise {sigma!r} must be a positive standard deviation (SI)")
    return {variables[0]: float(sigma)}


def _noise(problem: MapProblem, r: np.ndarray, dof: float, use=None) -> np.ndarray:
    """Per-row noise sigma: given, else the residual's RMS per variable (dof-corrected) over
    the rows in ``use`` (default all)."""
    var_rows = problem.row_variable()
    use = np.ones(r.size, bool) if use is None else use
    sig = np.empty(len(problem.variables))
    for i, v in enumerate(problem.variables):
        if problem.sigma_given is not None:
            sig[i] = problem.sigma_given[v]
        else:
            rv = r[(var_rows == i) & use]
            frac = rv.size / max(int(use.sum()), 1)
            sig[i] = np.sqrt(np.sum(rv**2) / max(rv.size - frac * dof, 1.0))
    return sig[var_rows], dict(zip(problem.variables, sig.tolist()))


def _score(problem: MapProblem, r: np.ndarray, use: np.ndarray) -> float:
    """Sum over variables of ln RMS of the residual rows in ``use``."""
    rows = problem.row_variable()
    return float(sum(np.log(np.sqrt(np.mean(r[(rows == i) & use] ** 2)) + 1e-300)
                     for i in range(len(problem.variables))))


def fit_level(problem: MapProblem, log_k_line: np.ndarray) -> np.ndarray:
    """Gauss-Newton on one uniform ln-k offset of the active pads (two simulations a step)."""
    s = problem.settings
    act = problem.active
    for _ in range(s.level_iter):
        b = np.repeat(log_k_line[None], 2, axis=0)
        b[1, act] += s.delta
        sims = problem._simulate(b)
        r = problem.residual(sims)
        g = (problem.residual(sims, 0) - problem.residual(sims, 1)) / s.delta
        w = 1.0 / _noise(problem, r, 1)[0] ** 2
        step = float(np.sum(w * g * r) / max(np.sum(w * g * g), 1e-300))
        step = float(np.clip(step, -s.max_step, s.max_step))
        log_k_line = log_k_line.copy()
        log_k_line[act] += step
        problem.progress(f"level: ln k {log_k_line[act].mean():.4f} "
                         f"(k = {np.exp(log_k_line[act].mean()):.4g} N/m), step {step:+.4f}")
        if abs(step) < 2e-3:
            break
    return log_k_line


def estimate_map(problem: MapProblem, log_k_start: np.ndarray | None = None) -> PadMap:
    """Levenberg-Marquardt Gauss-Newton on the ln-k map; posterior covariance at the end."""
    s = problem.settings
    theta_p = np.log(problem.k0)
    line = np.full(problem.pad_x_all.size, theta_p) if log_k_start is None else log_k_start.copy()
    baseline_sims = problem._simulate(line[None])
    baseline = {c.name: baseline_sims[c.name][0] for c in problem.channels}
    line = fit_level(problem, line)
    act = problem.active
    p_inv = np.where(problem.passed, 1.0 / s.prior_sd**2, 1.0 / s.edge_sd**2)
    lam, history, it = s.damping, [], 0
    best, best_r, retried = None, None, False
    use = np.ones(len(problem.channels) * int(problem.mask.sum()), bool)  # rows in the fit
    for it in range(1, s.max_iter + 1):
        sims = problem._simulate(problem.batch(line))
        r = problem.residual(sims)
        J = problem.jacobian(sims, line)
        if np.isfinite(s.far_field_limit):
            far = problem.far_field_ratio(sims) > s.far_field_limit
            if np.any(far & use):
                use &= ~far
                if best is not None:   # compared on the same rows
                    best = (_score(problem, best_r, use),) + best[1:]
        sig_rows, sig = _noise(problem, r, act.size, use)
        score = _score(problem, r, use)
        if best is not None and score > best[0] - 1e-4:
            if retried or s.damping_change <= 1 or lam * s.damping_change > s.max_damping:
                problem.progress(f"iteration {it}: residual no longer falls; keeping "
                                 f"iteration {best[1]}")
                break
            lam *= s.damping_change
            retried = True
            problem.progress(f"iteration {it}: fitted worse; damping raised to {lam:.3g}")
            line = best[2].copy()
            line[act] += np.clip(np.linalg.solve(best[3] + lam * np.diag(np.diag(best[3])),
                                                 best[7]), -s.max_step, s.max_step)
            continue
        if best is not None and not retried and s.damping_change > 1:
            lam = max(lam / s.damping_change, 1e-8)
        retried = False
        w = np.where(use, 1.0 / sig_rows**2, 0.0)
        th = line[act]
        JW = J.multiply(w[:, None]).tocsr()
        H = (J.T @ JW).toarray()
        g = JW.T @ r - p_inv * (th - theta_p)
        A = H + np.diag(p_inv)
        fit = {c.name: sims[c.name][0] for c in problem.channels}
        best, best_r = (score, it, line, A, H, sig, fit, g, line), r
        step = np.linalg.solve(A + lam * np.diag(np.diag(A)), g)
        step = np.clip(step, -s.max_step, s.max_step)
        sd = np.sqrt(np.diag(np.linalg.inv(A)))
        largest = float(np.abs(step[problem.passed]).max())
        relative = float(np.abs(step / sd)[problem.passed].max())
        left_out = int(use.size - use.sum())
        history.append({"iteration": it, "rms": {v: float(x) for v, x in sig.items()},
                        "max_step": largest, "damping": lam, "far_field_records": left_out})
        problem.progress(f"iteration {it}: residual RMS "
                         + ", ".join(f"{v} {x:.4g}" for v, x in sig.items())
                         + f"; largest ln-k step {largest:.4f} ({relative:.2f} sd, "
                         f"damping {lam:.2g}; {left_out} far-field records left out)")
        line = line.copy()
        line[act] += step
        if relative < s.tol:
            # a step within the map's uncertainty: take it without another batch, the fit
            # moved along the Jacobian
            moved = J @ step
            n_r = int(problem.mask.sum())
            fit = {c.name: fit[c.name] + moved[i * n_r:(i + 1) * n_r]
                   for i, c in enumerate(problem.channels)}
            best = (score, it, line, A, H, sig, fit, g, best[8])
            break
    # the best iterate: its map, covariance and fit (its step was below tol, or the next
    # iterate fitted worse, or the budget ended)
    _, it, line, A, H, sig, fitted, g, lin = best
    cov = np.linalg.inv(A)
    # the map's noise covariance without the weak prior on the passed pads (the nuisance
    # pads keep theirs)
    cov_like = np.linalg.inv(H + np.diag(np.where(problem.passed, 0.0, p_inv)))
    keep = np.flatnonzero(problem.reported)
    info = reported_information(H, g, lin[act], theta_p, p_inv, problem.reported)
    return PadMap(problem.pad_x_all[act][keep], act[keep], line[act][keep],
                  cov[np.ix_(keep, keep)], cov_like[np.ix_(keep, keep)], sig, problem.n_sims,
                  it, history, baseline, fitted, problem.y, line, info, use)


def reported_information(H, g, u0, theta_p, p_inv, reported):
    """The reported pads' likelihood exp(-u'Hu/2 + u'b) in ln k, from the Gauss-Newton
    linearisation at u0 (gradient g of the log-posterior there, prior precision p_inv around
    theta_p): the data's part is b = H u0 + J'W r with J'W r = g + p_inv (u0 - theta_p); the
    other pads keep their prior and are integrated out (Schur complement). Needs no inverse
    of H, which an unresolved map makes singular."""
    theta_p = np.broadcast_to(np.asarray(theta_p, float), u0.shape)
    b = H @ u0 + g + p_inv * (u0 - theta_p)
    r, n = np.flatnonzero(reported), np.flatnonzero(~reported)
    Hn = H[np.ix_(n, n)] + np.diag(p_inv[n])
    bn = b[n] + p_inv[n] * theta_p[n]
    Hrn = H[np.ix_(r, n)]
    X = np.linalg.solve(Hn, np.column_stack([Hrn.T, bn])) if n.size else np.zeros((0, r.size + 1))
    return H[np.ix_(r, r)] - Hrn @ X[:, :-1], b[r] - Hrn @ X[:, -1]
