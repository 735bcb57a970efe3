"""A bank of simulations drawn from the prior over theta, kept on disk and reused.

Member i of a bank draws its theta = (family, eq.-18 mean, eq.-18 CV, correlation length) and
then its field from its own generator ``sample_rngs(seed, [i])``, so the bank is the same
however it is grown, interrupted or resumed. Members are simulated in batches through the
batched runner (:meth:`vtcd.estimation.forward.Forward.simulate`) and saved chunk by chunk, with
every under-wheel channel on every record, so any later measurement on the same configuration
(vehicle, speed, line, irregularity, model settings) and prior reuses them whatever its
channels, noise or extent. The key is the configuration without its random tables (the truth
or the paper's generator there does not change the simulations), the target and the prior.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from vtcd.errors import VtcdError
from vtcd.estimation.forward import model_fingerprint
from vtcd.fields import field_from_spec, sample_rngs

BANK_VERSION = 1
FLOOR = 0.05   # smallest pad value of a bank field, as a fraction of its mean
THETA = ("mean", "cv", "correlation_length")   # a member's eq.-18 parameters, as Prior.bounds


@dataclass(frozen=True)
class Prior:
    """Independent uniform priors on the eq.-18 parameters; the family uniform over a list."""

    mean: tuple[float, float]                    # N/m, eq.-18 mean parameter
    cv: tuple[float, float] = (0.03, 0.3)        # eq.-18 CV parameter
    correlation_length: tuple[float, float] = (0.0, 5.0)   # m
    families: tuple[str, ...] = ("normal", "lognormal", "uniform")

    def __post_init__(self):
        for name in THETA:
            lo, hi = getattr(self, name)
            if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo < hi):
                raise VtcdError(f"prior {name} range ({lo}, {hi}) must satisfy 0 <= lo < hi")
        if self.cv[1] > 0.4:
            raise VtcdError(f"prior cv up to {self.cv[1]}: eq. 18's families allow CV <= 0.4")

    def draw(self, rng) -> dict:
        return {"family": self.families[int(rng.integers(len(self.families)))],
                "mean": float(rng.uniform(*self.mean)), "cv": float(rng.uniform(*self.cv)),
                "correlation_length": float(rng.uniform(*self.correlation_length))}

    @property
    def bounds(self):
        return tuple(getattr(self, name) for name in THETA)


def default_prior(nominal: float) -> Prior:
    """Means from half to one and a half times the configuration's value (2-6e7 N/m for the
    4e7 N/m pads), CV 0.03-0.3, correlation lengths 0-5 m, the three eq.-18 families."""
    return Prior(mean=(0.5 * nominal, 1.5 * nominal))


class Bank:
    """The bank of one configuration, target and prior (a folder of chunk files)."""

    def __init__(self, forward, key: str, prior: Prior, folder, seed: int = 0,
                 batch: int = 32, progress=None, label: str = "bank"):
        self.fw, self.key, self.prior, self.seed, self.batch = forward, key, prior, seed, batch
        self.label = label                       # names the simulations in progress messages
        self.progress = progress or (lambda msg: None)
        cfg_text = forward.config.replace(random=()).to_toml()
        ident = json.dumps({"config": cfg_text, "target": key, "prior": asdict(prior),
                            "seed": seed, "version": BANK_VERSION,
                            "model": model_fingerprint()}, sort_keys=True)
        self.tag = hashlib.sha1(ident.encode()).hexdigest()[:16]
        self.folder = Path(folder) / f"bank-{self.tag}"
        self.folder.mkdir(parents=True, exist_ok=True)
        meta = self.folder / "bank.json"
        if not meta.is_file():
            meta.write_text(ident)
        self.n_new = 0

    # ----------------------------------------------------------------- members
    def member(self, i: int) -> tuple[dict, np.ndarray]:
        """theta and field (n_pads,) of member i."""
        rng = sample_rngs(self.seed, [i])[0]
        th = self.prior.draw(rng)
        spec = {"distribution": th["family"], "cv": th["cv"],
                "correlation_length": th["correlation_length"]}
        field = field_from_spec(spec, th["mean"], self.fw.pad_spacing)
        values = field.sample(self.fw.pad_x.size, rng=[rng])[0]
        # eq. 18's normal family has mass below zero (3e-4 at CV 0.3); a stiffness cannot
        # be: the few such pads are held at 5 % of the mean
        return th, np.maximum(values, FLOOR * th["mean"])

    def _chunks(self) -> list[tuple[int, int, Path]]:
        out = []
        for p in sorted(self.folder.glob("chunk-*.npz")):
            a, b = p.stem.split("-")[1:3]
            out.append((int(a), int(b), p))
        return out

    def size(self) -> int:
        """Members stored without a gap from 0."""
        n = 0
        for a, b, _ in self._chunks():
            if a != n:
                break
            n = b
        return n

    def ensure(self, n: int) -> None:
        """Simulate the members not yet stored, up to n (progress with an ETA per batch)."""
        from vtcd.estimation.padmap import under_wheel_channels

        have = self.size()
        t0, done = time.perf_counter(), 0
        while have < n:
            stop = min(n, have + self.batch)
            thetas, fields = zip(*(self.member(i) for i in range(have, stop)))
            ds = self.fw.simulate(self.key, np.stack(fields))
            arrays = under_wheel_channels(ds)
            arrays["run_status"] = np.asarray(ds["run_status"].values)
            arrays["family"] = np.array([self.prior.families.index(t["family"])
                                         for t in thetas])
            for name in THETA:
                arrays[name] = np.array([t[name] for t in thetas])
            tmp = self.folder / f"part-{have:06d}.tmp.npz"
            np.savez(tmp, **arrays)
            tmp.replace(self.folder / f"chunk-{have:06d}-{stop:06d}.npz")
            done += stop - have
            self.n_new += stop - have
            rate = (time.perf_counter() - t0) / done
            self.progress(f"{self.label}: {stop}/{n} simulations, {rate:.2f} s each, "
                          f"ETA {rate * (n - stop):.0f} s")
            have = stop

    def load(self, n: int) -> dict:
        """Members 0..n-1: theta arrays and channels (n, n_records), run_status == 0 only."""
        parts = [np.load(p) for a, _, p in self._chunks() if a < n]
        out = {k: np.concatenate([z[k] for z in parts])[:n] for k in parts[0].files}
        for z in parts:
            z.close()
        ok = out.pop("run_status") == 0
        if ok.sum() < 0.9 * n:
            raise VtcdError(f"{n - ok.sum()} of {n} bank simulations diverged; narrow the prior "
                            "or check the configuration")
        return {k: v[ok] for k, v in out.items()}

    def baseline(self) -> dict:
        """Z(t | Omega): every under-wheel channel for uniform pads at the nominal value."""
        from vtcd.estimation.padmap import under_wheel_channels

        path = self.folder / "baseline.npz"
        if path.is_file():
            with np.load(path) as z:
                return {k: z[k][0] for k in z.files}
        k0 = self.fw.nominal(self.key)
        got = under_wheel_channels(self.fw.simulate(self.key,
                                                    np.full((1, self.fw.pad_x.size), k0)))
        tmp = self.folder / "baseline.tmp.npz"
        np.savez(tmp, **got)
        tmp.replace(path)
        self.n_new += 1
        return {k: v[0] for k, v in got.items()}
