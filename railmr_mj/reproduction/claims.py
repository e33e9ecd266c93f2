"""The paper's claims (docs/model.md §6.2), each checked against measured numbers: PASS / FAIL / REPORTED.

One job: turn the reproduction's measured tables into a list of claim records
(:class:`railmr_mj.reproduction.results.Claim`). Thresholds for
the paper's words ("≈", "well below", "about 50 %") are fixed here and printed with each claim.
The paper's numbers come from :mod:`railmr_mj.reproduction.paper_table3` (the one place they are typed).

Every record has a ``kind``:

* ``"paper claim"`` — a statement of the paper checked against our measurements (a
  reproduction can pass or fail it);
* ``"model property"`` — a statement that follows from the model itself whatever the data
  (kept as a check of the implementation, not a reproduction): periodic roll ≡ 0 because the
  periodic input has z_r = z_l on a laterally symmetric vehicle, and the MR forces are
  dissipative because the Spencer damper is a passive device.

Random-input "below" claims are paired over seeds: PASS needs the mean reduction > 0 AND the
row lower than the reference in every seed, for all 7 quantities.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from railmr_mj.analysis.metrics import reduction
from railmr_mj.reproduction.paper_table3 import PAPER_REDUCTIONS, PAPER_RMS, paper_reduction
from railmr_mj.reproduction.results import Claim
from railmr_mj.reproduction.rows import row_label
from railmr_mj.vocabulary import TABLE3_KEYS

__all__ = ["PAPER_RMS", "PAPER_REDUCTIONS", "random_claims", "periodic_claims", "energy_claims",
           "figure4_claim", "summary", "APPROX", "WELL_BELOW", "HALF_BAND", "ROLL_SMALL",
           "PAPER_CLAIM", "MODEL_PROPERTY", "Claim"]

PAPER_CLAIM = "paper claim"
MODEL_PROPERTY = "model property"

APPROX = 0.15  # "≈": within ±15 %
WELL_BELOW = 30.0  # "well below": at least 30 % lower (the paper's Off-vs-Passive roll: 78 %)
HALF_BAND = (35.0, 65.0)  # "about 50 %": a reduction between 35 and 65 %
ROLL_SMALL = 1e-3  # "roll small": roll RMS below 1e-3 × pitch RMS (both rad/s²)


def _fmt(v: float) -> str:
    return f"{v:+.1f} %"


def _claim(cid: str, text: str, passed: bool | None, evidence: str, kind: str = PAPER_CLAIM,
           note: str = "", **numbers) -> Claim:
    status = "REPORTED" if passed is None else ("PASS" if passed else "FAIL")
    return Claim(id=cid, claim=text, status=status, kind=kind, note=note,
                 passed=None if passed is None else bool(passed), evidence=evidence,
                 numbers=numbers)


def random_claims(rms: Mapping[str, Mapping[str, float]], per_seed: Mapping[str, list],
                  row: str = "semiactive") -> list[Claim]:
    """Random-input claims for controller row ``row``.

    "``row`` below REF in all 7 quantities" passes only if, for every quantity, the mean
    reduction over seeds is > 0 AND ``row`` is lower than REF in every seed (paired: the same
    track for both); the evidence names the quantities that fail either test.

    Parameters
    ----------
    rms : {row: {key: RMS}}
        Mean over seeds (SI).
    per_seed : {row: [ {key: RMS}, ... ]}
        The same per seed, in the same seed order for every row (paired comparison).
    """
    out = []
    n = len(per_seed[row])
    for ref in ("passive", "passive_off", "passive_on"):
        if len(per_seed[ref]) != n:
            raise ValueError(f"paired test needs the same seeds: {row} has {n}, {ref} "
                             f"{len(per_seed[ref])}")
        red = {k: reduction(rms[row][k], rms[ref][k]) for k in TABLE3_KEYS}
        wins = {k: int(sum(s[k] < r[k] for s, r in zip(per_seed[row], per_seed[ref])))
                for k in TABLE3_KEYS}
        failed = {k: [] for k in TABLE3_KEYS}
        for k in TABLE3_KEYS:
            if not red[k] > 0:
                failed[k].append("mean not lower")
            if wins[k] < n:
                failed[k].append(f"higher or equal in {n - wins[k]}/{n} seeds")
        failed = {k: v for k, v in failed.items() if v}
        ok = not failed
        ev = "; ".join(f"{k} {_fmt(red[k])} (paper {PAPER_REDUCTIONS[ref][k]:.1f} %, lower in "
                       f"{wins[k]}/{n} seeds)" for k in TABLE3_KEYS)
        verdict = ("all 7 lower in the mean and in every seed" if ok else
                   "failed the paired test (mean lower and lower in every seed): "
                   + ", ".join(f"{k} ({', '.join(v)})" for k, v in failed.items()))
        out.append(_claim(f"random-{row}-below-{ref}",
                          f"random input: {row} below {row_label(ref)} in all 7 quantities "
                          f"(mean and every seed, paired)",
                          ok, "reduction vs " + row_label(ref) + ": " + ev + ". " + verdict,
                          reductions=red, wins=wins, seeds=n, failed=list(failed)))
    red = reduction(rms["passive_off"]["roll"], rms["passive"]["roll"])
    out.append(_claim("random-off-roll", "random input: Passive Off roll well below Passive roll "
                      f"(≥ {WELL_BELOW:.0f} % lower)", red >= WELL_BELOW,
                      f"Off roll {rms['passive_off']['roll']:.3e} vs Passive {rms['passive']['roll']:.3e} "
                      f"rad/s²: {red:.1f} % lower (paper "
                      f"{paper_reduction('passive_off', 'passive', 'roll'):.1f} %)", reduction=red))
    return out


def periodic_claims(rms: Mapping[str, Mapping[str, float]], row: str = "semiactive") -> list[Claim]:
    """Periodic-input claims (one deterministic run per configuration)."""
    p, off, on, semi = rms["passive"], rms["passive_off"], rms["passive_on"], rms[row]
    out = []
    ratio = {k: off[k] / p[k] for k in ("vertical", "pitch")}
    out.append(_claim("periodic-passive-approx-off", f"periodic: Passive ≈ Passive Off (±{APPROX:.0%})",
                      all(abs(r - 1) <= APPROX for r in ratio.values()),
                      "; ".join(f"{k}: Off/Passive = {r:.3f}" for k, r in ratio.items()), ratio=ratio))
    ratio = {k: on[k] / off[k] for k in ("vertical", "pitch")}
    out.append(_claim("periodic-on-worse", "periodic: Passive On worse than Passive Off",
                      all(r > 1 for r in ratio.values()),
                      "; ".join(f"{k}: On/Off = {r:.3f}" for k, r in ratio.items()), ratio=ratio))
    red = {k: reduction(semi[k], on[k]) for k in ("vertical", "pitch")}
    lo, hi = HALF_BAND
    out.append(_claim(f"periodic-{row}-half-of-on",
                      f"periodic: {row} about 50 % below Passive On in vertical and pitch "
                      f"({lo:.0f}–{hi:.0f} %)", all(lo <= r <= hi for r in red.values()),
                      "; ".join(f"{k}: {r:.1f} % below On" for k, r in red.items()), reductions=red))
    worst = max(rms[c]["roll"] / rms[c]["pitch"] for c in rms)
    out.append(_claim("periodic-roll-small", f"periodic: roll small (roll/pitch < {ROLL_SMALL:g})",
                      worst < ROLL_SMALL, f"largest roll/pitch RMS ratio over all rows: {worst:.2e}",
                      kind=MODEL_PROPERTY,
                      note="follows from the model: the periodic input has z_r = z_l and the "
                      "vehicle is laterally symmetric, so roll is identically 0 (round-off only)",
                      worst_ratio=worst))
    return out


def energy_claims(power: Mapping[str, Mapping[str, list]], infeasible: Mapping[str, Mapping[str, float]],
                  viscous_infeasible: float) -> list[Claim]:
    """MR forces never inject energy on average; share of time the desired force is infeasible.

    Parameters
    ----------
    power : {input: {row: [mean power per damper, W]}}
    infeasible : {input: {row: share}}
        Desired-force infeasibility for controlled rows, own-force for Off/On rows.
    viscous_infeasible : float
        The same test on the Passive row's viscous force −csz·δ̇ (must be 0: sign check).
    """
    worst = max(max(v) for rows in power.values() for v in rows.values())
    where = [f"{inp}/{row}" for inp, rows in power.items() for row, v in rows.items() if max(v) > 0]
    out = [_claim("energy-dissipative", "MR forces never inject energy on average (mean f·δ̇ ≤ 0 for "
                  "every damper, every MR run)", worst <= 0.0,
                  f"largest mean damper power {worst:.3e} W" + (f" (positive in {', '.join(where)})"
                                                               if where else ""),
                  kind=MODEL_PROPERTY,
                  note="follows from the model: the Spencer damper is a passive device, its "
                  "force can only dissipate whatever voltage the controller sends",
                  worst_power=worst)]
    ev = "; ".join(f"{inp} {row}: {100 * s:.1f} %" for inp, rows in infeasible.items()
                   for row, s in rows.items())
    out.append(_claim("infeasible-share", "share of time the desired force is infeasible "
                      "(f_d·δ̇ > 0; for Off/On rows: the damper's own force)", None,
                      ev + f"; sign check, Passive viscous force −csz·δ̇: {100 * viscous_infeasible:.1f} %",
                      shares={k: dict(v) for k, v in infeasible.items()},
                      viscous=viscous_infeasible))
    return out


def figure4_claim(rms_error: Mapping[str, float]) -> Claim:
    """Figure 4: the controlled force tracks f_d better than Passive Off and Passive On."""
    c, off, on = rms_error["controlled"], rms_error["passive_off"], rms_error["passive_on"]
    return _claim("figure4-tracking", "Figure 4: controlled damper force tracks f_d better than "
                  "Passive Off and Passive On", bool(c < off and c < on),
                  f"RMS error controlled {c:.0f} N, Off {off:.0f} N, On {on:.0f} N",
                  rms_error=dict(rms_error))


def summary(claims: list[Claim]) -> dict:
    """Counts of PASS / FAIL / REPORTED over the paper claims, and the same for the model
    properties under ``"model_properties"`` (those are not reproductions)."""
    def count(kind):
        s = [c.status for c in claims if c.kind == kind]
        return {k: int(np.sum([x == k for x in s])) for k in ("PASS", "FAIL", "REPORTED")}
    return {**count(PAPER_CLAIM), "model_properties": count(MODEL_PROPERTY)}
