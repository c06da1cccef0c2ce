"""Aggregates of a learning claim, with rliable (Agarwal et al., 2021): scores normalised per
case by a reference policy, interquartile mean (IQM) with stratified-bootstrap 95 %
confidence intervals, the probability of improvement over the reference, and performance
profiles.

Scores here are errors (lower is better): a normalised score of 0.9 on a case is 10 % less
error than the reference policy's on that case. rliable's figures are written for higher-is-
better scores, so the probability of improvement and the profile are taken on negated
scores (P(-x > -y) = P(x < y)); the IQM is the same either way.
"""
import warnings
from collections import defaultdict
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np


def score_matrix(rows: Sequence[Dict], policies: Sequence[str], key: str, reference: str,
                 cases: Optional[Sequence[str]] = None) -> Tuple[np.ndarray, List[str]]:
    """(runs x cases) of ``key`` normalised per case by ``reference``'s mean over its rows.

    ``policies`` are the runs of one group: each is one run (its rows averaged over
    evaluation seeds per case). A single fixed policy given alone counts each evaluation
    seed as a run instead (there is no training seed to vary)."""
    by = defaultdict(list)
    for r in rows:
        by[(r["policy"], r["contour"], r["seed"])].append(r["metrics"][key])
    cases = list(cases) if cases is not None else sorted({r["contour"] for r in rows})
    ref = {c: np.mean([v for (p, cc, _), vs in by.items() if p == reference and cc == c for v in vs]) for c in cases}
    for c, v in ref.items():
        if not np.isfinite(v) or v <= 0:
            raise ValueError(f"reference {reference!r} has no positive {key} on case {c!r}")
    seeds = sorted({r["seed"] for r in rows})
    out = []
    if len(policies) == 1:  # its own seeds: an oracle row may have run one noise seed only
        for s in sorted({r["seed"] for r in rows if r["policy"] == policies[0]}):
            out.append([np.mean(by[(policies[0], c, s)]) / ref[c] for c in cases])
    else:
        for p in policies:
            out.append([np.mean([v for s in seeds for v in by[(p, c, s)]]) / ref[c] for c in cases])
    return np.array(out, dtype=float), cases


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean over all runs and cases (rliable.metrics.aggregate_iqm)."""
    from rliable import metrics

    return float(metrics.aggregate_iqm(scores))


def interval_estimates(score_dict: Dict[str, np.ndarray], reference: str, reps: int = 2000,
                       seed: int = 0, improvement: bool = True) -> Dict[str, Dict[str, float]]:
    """Per group: IQM and its 95 % stratified-bootstrap interval, and (``improvement``) the
    probability of improvement over ``reference`` (P(score < reference's score), averaged over
    cases) with its interval, the slow part: its bootstrap compares every pair of runs."""
    from rliable import library, metrics

    with warnings.catch_warnings():  # arch 7 deprecates the RandomState that rliable 1.2 passes
        warnings.simplefilter("ignore", FutureWarning)
        point, interval = library.get_interval_estimates(
            score_dict, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=reps,
            random_state=np.random.RandomState(seed))
        pairs = {name: [-s, -score_dict[reference]] for name, s in score_dict.items() if name != reference}
        p_point, p_interval = library.get_interval_estimates(
            pairs, lambda x, y: np.array([metrics.probability_of_improvement(x, y)]), reps=reps,
            random_state=np.random.RandomState(seed + 1)) if pairs and improvement else ({}, {})
    out = {}
    for name in score_dict:
        entry = {"iqm": float(point[name][0]), "iqm_low": float(interval[name][0, 0]),
                 "iqm_high": float(interval[name][1, 0]), "runs": int(score_dict[name].shape[0])}
        if name in p_point:
            entry.update(p_improvement=float(p_point[name][0]), p_improvement_low=float(p_interval[name][0, 0]),
                         p_improvement_high=float(p_interval[name][1, 0]))
        out[name] = entry
    return out


def error_profiles(score_dict: Dict[str, np.ndarray], taus: np.ndarray, reps: int = 2000,
                   seed: int = 0) -> Dict[str, Tuple[np.ndarray, Tuple[np.ndarray, np.ndarray]]]:
    """Share of (run, case) scores below tau, with 95 % bands: {name: (profile, (low, high))}."""
    from rliable import library

    np.random.seed(seed)  # create_performance_profile's bootstrap draws from numpy's global state
    negated = {k: -v for k, v in score_dict.items()}
    profiles, cis = library.create_performance_profile(negated, -np.asarray(taus), reps=reps)
    return {k: (profiles[k], (cis[k][0], cis[k][1])) for k in score_dict}
