"""`contour-gym reproduce` with the shipped policies: the paper's experiments (contour_gym.paper)
plus the shipped tuned gains, agent and baselines on the held-out suite (errors in um)."""
import importlib.util
import os
from typing import Dict, List, Optional, Sequence, TextIO

from contour_gym.paper import reproduce as paper_reproduce

from .policies import SHIPPED_DIR


def shipped_policies() -> List[str]:
    """The policies to compare: the baselines, plus the shipped tuned gains and agent where present
    (the agent needs the rl extra: stable-baselines3 and torch)."""
    policies = ["reference", "vg-ccc", "ismc"]
    if os.path.isfile(os.path.join(SHIPPED_DIR, "tuned_gains.json")):
        policies.insert(0, "tuned")
    if os.path.isdir(os.path.join(SHIPPED_DIR, "agent")) and importlib.util.find_spec("stable_baselines3"):
        policies.insert(0, "pretrained")
    return policies


def heldout_comparison(seeds: int = 3) -> Dict:
    """The shipped policies on the held-out suite, bench preset: per policy and contour, in um."""
    from .evaluation import evaluate, summary_table

    policies = shipped_policies()
    rows, _ = evaluate(policies, suite="heldout", plant="bench", seeds=seeds)
    return {"policies": policies, "seeds": seeds, "table": summary_table(rows)}


def reproduce(out_dir: str, quick: bool = False, presets: Sequence[str] = ("ideal", "lab", "bench"),
              show_progress: bool = True, out: Optional[TextIO] = None, force: bool = False) -> Dict:
    """The paper's experiments and the shipped policies' held-out comparison; returns the dict
    written to out_dir/reproduce.json (see contour_gym.paper.reproduce.reproduce)."""
    return paper_reproduce.reproduce(out_dir, quick=quick, presets=presets, show_progress=show_progress, out=out,
                                     comparison=heldout_comparison, force=force)
