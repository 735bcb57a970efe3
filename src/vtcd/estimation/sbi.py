"""Simulation-based inference over theta = (family, mean, CV, correlation length).

1. A bank of simulations from the prior (:mod:`vtcd.estimation.bank`), reused across
   measurements on the same configuration.
2. Features of each response: level, spread and spectrum of the response and of its difference
   to the irregularity-only response (:mod:`vtcd.estimation.summaries`), on the records the
   measurement covers, with white noise of the measurement's sigma added to the simulations
   (given, or estimated from the measured record's fourth differences less the model's own).
3. Semi-automatic summaries (a ridge regression of theta on the features, fitted on the bank,
   or with ``pilot_fraction`` < 1 on the members nearest to the record in the features) and ABC
   rejection with local-linear regression adjustment (:mod:`vtcd.estimation.abc`).
4. With ``rounds`` > 1, further rounds: members simulated in the box the last posterior and
   the record's feature-nearest members occupy, and step 3 repeated there
   (:func:`refined_region`).

The bank draws the eq.-18 parameters from the prior box; inference is on each draw's actual
mean and CV (they differ from the eq.-18 parameters for the log-normal and the uniform family),
adjusted on the log scale, and on the correlation length, adjusted on the logit scale of its
prior range. The family's posterior
probabilities are the kernel-weighted shares of the kept members (ABC model choice).
Posterior-predictive check: the kept members are draws of the response given the observed
summaries; the observed level and spread of d are ranked among theirs.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from vtcd.errors import VtcdError
from vtcd.estimation.abc import (choose_summaries, from_unbounded, outside_bank, pilot_nearest,
                                 rejection_regression, to_unbounded, weighted_quantiles)
from vtcd.estimation.bank import THETA, Bank, Prior, default_prior
from vtcd.estimation.hierarchical import _mean_ratio, cv_eq18_from_cv
from vtcd.estimation.measured import on_records
from vtcd.estimation.summaries import NAMES, noise_from_differences, response_features
from vtcd.fields import make_marginal


@dataclass
class SbiSettings:
    n_simulations: int = 256       # bank members used (simulated once, then reused)
    pilot_fraction: float = 1.0    # share of the bank the pilot step keeps (1: no pilot)
    accept_fraction: float = 0.3   # share of the pilot's members kept by the rejection step
    prior: Prior | None = None     # default: default_prior(the configuration's value)
    seed: int = 0                  # the bank's seed
    batch: int = 32                # simulations per batched run
    rounds: int = 1                # 2 or more: further rounds in the posterior's box
    round_simulations: int = 128   # new simulations per further round


@lru_cache(maxsize=8)
def _moment_table(kind: str):
    """Actual mean / eq.-18 mean and actual CV on a grid of eq.-18 CVs."""
    cvs = np.linspace(0.0, 0.4, 81)
    ratio, actual = np.ones_like(cvs), cvs.copy()
    if kind != "normal":
        for i, c in enumerate(cvs[1:], start=1):
            m = make_marginal(kind, 1.0, float(c))
            ratio[i], actual[i] = m.mean(), m.std() / m.mean()
    return cvs, ratio, actual


def BOUNDS(prior):
    """Scales of the adjustment: ln mean and ln CV (unbounded), logit of L_c's prior range."""
    lo, hi = prior.correlation_length
    return ("log", "log", (lo, hi))


def actual_moments(families, mean18, cv18, names):
    """The actual mean (N/m) and CV of each eq.-18 (family, mean, CV)."""
    mean, cv = np.empty(len(mean18)), np.empty(len(mean18))
    for f, kind in enumerate(names):
        sel = np.asarray(families) == f
        g, ratio, actual = _moment_table(kind)
        mean[sel] = mean18[sel] * np.interp(cv18[sel], g, ratio)
        cv[sel] = np.interp(cv18[sel], g, actual)
    return mean, cv


class SbiProblem:
    """Measured channels on the model's records, the bank and the features of both."""

    def __init__(self, forward, key, measured, sigma=None, settings=None, cache_dir=None,
                 progress=None):
        from vtcd.estimation.padmap import _sigma_per_variable

        self.fw, self.key = forward, key
        self.s = settings or SbiSettings()
        self.channels = measured.channels
        self.variables = sorted({c.variable for c in self.channels})
        vals, self.mask = on_records(measured, forward.record_x(), forward.length,
                                     forward.pad_spacing)
        self.y = {n: v[self.mask] for n, v in vals.items()}
        self.sigma_given = _sigma_per_variable(sigma, self.variables)
        self.prior = self.s.prior or default_prior(forward.nominal(key))
        if cache_dir is None:
            raise VtcdError("the simulation bank needs a cache folder (--cache DIR)")
        self.bank = Bank(forward, key, self.prior, cache_dir, self.s.seed, self.s.batch,
                         progress)
        self.dx = float(np.median(np.diff(forward.record_x())))

    def on_mask(self, arrays: dict) -> dict:
        return {c.name: np.asarray(arrays[c.name], float)[..., self.mask]
                for c in self.channels}

    def noise(self, base: dict, sims: dict) -> dict[str, float]:
        """Noise sigma per variable: given, or the measured record's fourth-difference level
        less the model's own (the median over the noise-free bank members, in quadrature): a
        wheel-rail force has high-frequency content of its own that the differences also see,
        and the bank members carry it already."""
        if self.sigma_given is not None:
            return dict(self.sigma_given)
        out = {}
        for var in self.variables:
            names = [c.name for c in self.channels if c.variable == var]
            obs = np.mean([noise_from_differences(self.y[n] - base[n]) ** 2 for n in names])
            own = np.median(np.mean([[noise_from_differences(row - base[n]) ** 2
                                      for row in sims[n]] for n in names], axis=0))
            out[var] = float(np.sqrt(max(obs - own, 0.0)))
        return out

    def add_noise(self, sims: dict, sigma: dict, stream: int = 0) -> dict:
        """White noise on every member, member i of a round from its own stream
        (reproducible; round 0 is the bank)."""
        n = next(iter(sims.values())).shape[0]
        key = [self.s.seed, 7] + ([stream] if stream else [])
        rngs = [np.random.default_rng(np.random.SeedSequence(key + [i])) for i in range(n)]
        out = {}
        for c in self.channels:
            e = np.stack([r.standard_normal(sims[c.name].shape[1]) for r in rngs])
            out[c.name] = sims[c.name] + sigma[c.variable] * e
        return out

    def features(self, channels: dict, base: dict) -> np.ndarray:
        return response_features(channels, base, self.variables, self.dx,
                                 self.fw.pad_spacing)


def sbi_posterior(problem: SbiProblem):
    """Bank, features, summaries and the ABC posterior; everything the result needs. With
    ``rounds`` > 1, each further round simulates members in the box the last posterior
    occupies (:func:`refined_region`) and repeats the inference there, on them and on the
    earlier members inside the box."""
    s = problem.s
    base = problem.on_mask(problem.bank.baseline())
    problem.bank.ensure(s.n_simulations)
    members = problem.bank.load(s.n_simulations)
    clean = problem.on_mask(members)
    sigma = problem.noise(base, clean)
    f_bank = problem.features(problem.add_noise(clean, sigma), base)
    f_obs = problem.features({n: v[None] for n, v in problem.y.items()}, base)[0]
    region, n_new, regions = problem.prior, problem.bank.n_new, []
    got = abc_posterior(problem, members, f_bank, f_obs, region)
    for r in range(1, s.rounds):
        region = refined_region(region, got)
        regions.append(region)
        extra = Bank(problem.fw, problem.key, region, problem.bank.folder.parent,
                     _round_seed(s.seed, r), s.batch, problem.bank.progress,
                     label=f"round {r + 1} of {s.rounds}")
        extra.ensure(s.round_simulations)
        n_new += extra.n_new
        new = extra.load(s.round_simulations)
        f_new = problem.features(problem.add_noise(problem.on_mask(new), sigma, stream=r), base)
        inside = in_region(members, region)
        members = {k: np.concatenate([v[inside], new[k]]) for k, v in members.items()}
        f_bank = np.vstack([f_bank[inside], f_new])
        got = abc_posterior(problem, members, f_bank, f_obs, region)
    got.update(sigma=sigma, n_new=n_new, n_simulations=s.n_simulations
               + (s.rounds - 1) * s.round_simulations,
               regions=[dict(zip(THETA, map(list, g.bounds))) for g in regions])
    return got


def abc_posterior(problem: SbiProblem, members: dict, f_bank: np.ndarray, f_obs: np.ndarray,
                  prior: Prior) -> dict:
    """Pilot, summaries, rejection and adjustment on the members (drawn uniformly in
    ``prior``'s box), on the scales of that box."""
    s, names = problem.s, problem.prior.families
    mean, cv = actual_moments(members["family"], members["mean"], members["cv"], names)
    theta = np.column_stack([mean, cv, members["correlation_length"]])
    eq18 = np.column_stack([members[k] for k in THETA])
    theta_u = to_unbounded(theta, BOUNDS(prior))
    onehot = np.eye(len(names))[members["family"]][:, :-1]
    pilot = pilot_members(f_bank, f_obs, s.pilot_fraction)
    smap, kept, r2 = choose_summaries(f_bank[pilot], np.hstack([theta_u, onehot])[pilot])
    n_acc = int(np.clip(round(s.accept_fraction * pilot.size), 20, pilot.size))
    post = rejection_regression(theta_u[pilot], smap(f_bank[pilot]), smap(f_obs[None])[0],
                                n_acc)
    post.accepted = pilot[post.accepted]
    labels = ["ln_mean", "ln_cv", "logit_correlation_length"] + [f"is_{k}" for k in names[:-1]]
    feature_names = [f"{var}:{n}" for var in problem.variables for n in NAMES]
    return {"post": post, "draws": from_unbounded(post.draws, BOUNDS(prior)),
            "family": members["family"][post.accepted], "names": names,
            "outside": outside_bank(f_bank, f_obs, feature_names),
            "f_bank": f_bank, "f_obs": f_obs, "n_bank": theta.shape[0],
            "n_pilot": int(pilot.size), "region": prior,
            "near_theta": eq18[pilot_nearest(f_bank, f_obs, max(8, theta.shape[0] // 20))],
            "summary_r2": {k: round(float(v), 3) for k, v in zip(labels, r2)},
            "summaries_used": [labels[i] for i in kept]}


def refined_region(prior: Prior, got: dict, widen: float = 0.25) -> Prior:
    """The box of a further round: per parameter, the range of the posterior's adjusted draws
    and of the members nearest to the record in the features (``got["near_theta"]``, the
    feature-nearest 5 %: where the record's features say the truth is, even where the
    summaries' regression is wrong), widened by ``widen`` of that range on each side, within
    the current box (the truncated prior of Fearnhead and Prangle's pilot run). The actual
    mean and CV stand for the eq.-18 parameters here; the widening covers their difference."""
    draws = got["draws"]
    box = []
    for j, (lo, hi) in enumerate(prior.bounds):
        v = np.concatenate([draws[:, j], got["near_theta"][:, j]])
        a, b = float(v.min()), float(v.max())
        pad = widen * max(b - a, 1e-3 * (hi - lo))
        box.append((max(lo, a - pad), min(hi, b + pad)))
    return Prior(mean=box[0], cv=box[1], correlation_length=box[2], families=prior.families)


def in_region(members: dict, region: Prior) -> np.ndarray:
    """Members whose eq.-18 parameters lie inside the region's box."""
    ok = np.ones(members["mean"].size, bool)
    for name, (lo, hi) in zip(THETA, region.bounds):
        ok &= (members[name] >= lo) & (members[name] <= hi)
    return ok


def _round_seed(seed: int, r: int) -> int:
    """The seed of round r's members: their own streams, not the bank's."""
    return int(np.random.SeedSequence([seed, 1009, r]).generate_state(1)[0])


def pilot_members(f_bank: np.ndarray, f_obs: np.ndarray, fraction: float) -> np.ndarray:
    """The pilot step's bank members in bank order: the share ``fraction`` nearest to the record
    in the features, at least 60 (or the whole bank if it is smaller)."""
    n = f_bank.shape[0]
    k = int(np.clip(round(fraction * n), min(60, n), n))
    return np.arange(n) if k == n else np.sort(pilot_nearest(f_bank, f_obs, k))


def summarise(problem: SbiProblem, got: dict) -> tuple[dict, dict]:
    """Result fields and arrays of the posterior (same names as the other methods)."""
    post, draws, fam, names = got["post"], got["draws"], got["family"], got["names"]
    w = post.weights
    probs = {k: float(w[fam == i].sum()) for i, k in enumerate(names)}
    family = max(probs, key=probs.get)
    mean, cv, lc = draws.T
    q = (0.05, 0.5, 0.95)
    m_q, c_q, l_q = (weighted_quantiles(v, w, q) for v in (mean, cv, lc))
    # the estimated PDF: the chosen family with the posterior medians of mean and CV
    c18 = cv_eq18_from_cv(family, c_q[1])
    marg = make_marginal(family, m_q[1] / _mean_ratio(family, c18), c18)
    pdf_x = np.linspace(marg.ppf(1e-4), marg.ppf(1 - 1e-4), 401)
    values = {"method": "sbi", "target": problem.key, "family": family,
              "family_probabilities": probs, "mean": float(marg.mean()),
              "cv": float(marg.std() / marg.mean()), "correlation_length": l_q[1],
              "mean_interval_90": [m_q[0], m_q[2]], "cv_interval_90": [c_q[0], c_q[2]],
              "correlation_length_interval_90": [l_q[0], l_q[2]],
              "summary_r2": got["summary_r2"], "summaries_used": got["summaries_used"],
              "noise_sigma": got["sigma"], "n_simulations": got["n_simulations"] + 1,
              "n_new_simulations": got["n_new"], "n_accepted": int(post.accepted.size),
              "n_pilot": got["n_pilot"], "rounds": problem.s.rounds,
              "round_regions": got["regions"],
              "bank": str(problem.bank.folder),
              "prior": {"families": list(names), "mean": list(problem.prior.mean),
                        "cv": list(problem.prior.cv),
                        "correlation_length": list(problem.prior.correlation_length)},
              "predictive_check": predictive_check(problem, got),
              "features_outside_bank": got["outside"],
              "diagnostics": bank_notes(got["outside"], got["n_bank"])
              + region_notes(problem.prior, got["region"], draws, w)}
    return values, {"pdf_x": pdf_x, "pdf": marg.pdf(pdf_x)}


def bank_notes(outside: list[str], n_bank: int) -> list[str]:
    """A warning when the measured summary features lie outside every bank member's: the
    estimate then extrapolates the bank (e.g. a long record of a truth at a corner of the
    prior, whose features are more precise than the bank is dense)."""
    if not outside:
        return []
    shown = ", ".join(outside[:4]) + (f" and {len(outside) - 4} more" if len(outside) > 4 else "")
    return [f"the measured record's features {shown} lie outside all {n_bank} bank "
            "simulations: the sbi estimate extrapolates the bank and its intervals are not "
            "supported by it; run further rounds where the record is (--rounds 3), grow the "
            "bank (--simulations) or use --method map"]


def region_notes(prior: Prior, region: Prior, draws: np.ndarray,
                 weights: np.ndarray) -> list[str]:
    """A warning when a further round's box cuts the posterior: its 90 % interval reaching an
    edge of the box that is not an edge of the prior (the truncation then is not harmless)."""
    out = []
    for j, (name, (plo, phi), (lo, hi)) in enumerate(zip(THETA, prior.bounds, region.bounds)):
        q05, q95 = weighted_quantiles(draws[:, j], weights, (0.05, 0.95))
        tol = 0.02 * (hi - lo)
        if (lo > plo and q05 - lo < tol) or (hi < phi and hi - q95 < tol):
            out.append(f"the posterior's {name} reaches the edge ({lo:.4g}, {hi:.4g}) of the "
                       "last round's box: run another round (--rounds) or widen the prior")
    return out


def predictive_check(problem: SbiProblem, got: dict) -> dict:
    """Observed level and spread of d = y - Z(t | Omega) against the kept members' (their
    weighted 90 % range and the observed value's rank; a rank near 0 or 1 flags a misfit)."""
    post = got["post"]
    out = {}
    for j, var in enumerate(problem.variables):
        row = {}
        for feat in ("level_d", "ln_std_d", "ln_power_d_0.7-1.5"):
            col = j * len(NAMES) + NAMES.index(feat)
            sims = got["f_bank"][post.accepted, col]
            obs = float(got["f_obs"][col])
            lo, hi = weighted_quantiles(sims, post.weights, (0.05, 0.95))
            rank = float(np.sum(post.weights[sims <= obs]))
            if feat == "ln_std_d":
                feat, obs, lo, hi = "rms_vs_uniform_pads", np.exp(obs), np.exp(lo), np.exp(hi)
            row[feat] = {"observed": float(obs), "predictive_90": [float(lo), float(hi)],
                         "rank": rank}
        row["noise_sigma"] = float(got["sigma"][var])
        out[var] = row
    return out


def sbi_method(fw, m, target, noise=None, cache_dir=None, progress=None, **options):
    from vtcd.estimation.api import EstimateResult

    unknown = set(options) - set(SbiSettings.__dataclass_fields__)
    if unknown:
        raise VtcdError(f"--method sbi does not take {', '.join(sorted(unknown))}; it takes "
                        "n_simulations, pilot_fraction, accept_fraction, prior, seed, batch, "
                        "rounds, round_simulations")
    settings = SbiSettings(**options)
    if settings.rounds < 1 or (settings.rounds > 1 and settings.round_simulations < 40):
        raise VtcdError(f"rounds={settings.rounds}, round_simulations="
                        f"{settings.round_simulations}: rounds must be 1 or more and a further "
                        "round needs at least 40 simulations (e.g. rounds=2, 128)")
    if not 0 < settings.pilot_fraction <= 1:
        raise VtcdError(f"pilot_fraction={settings.pilot_fraction}: it is the share of the bank "
                        "the pilot step keeps, in (0, 1] (e.g. 0.4; 1 fits on the whole bank)")
    if settings.n_simulations < 40:
        raise VtcdError(f"n_simulations={settings.n_simulations}: the summaries' regression "
                        "needs at least 40 bank simulations (e.g. 256)")
    problem = SbiProblem(fw, target, m, sigma=noise, settings=settings, cache_dir=cache_dir,
                         progress=progress)
    values, arrays = summarise(problem, sbi_posterior(problem))
    return EstimateResult("sbi", target, values, arrays)
