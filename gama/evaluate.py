"""What ``gama evaluate`` computes: Table 1's state-map error of a saved alignment and zero-shot GAMA-PA on the
pair's target tasks (paper, "GAMA - Policy Adapt"), next to the self expert."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from gama.adapt import adapt_policy, behavioral_cloning
from gama.alignment import Alignment, alignment_directory
from gama.datasets import load_task_set
from gama.demos import transitions
from gama.domains import get_pair
from gama.errors import UsageError
from gama.metrics import EVAL_SEED, expert_states, state_map_error
from gama.rollouts import mean_return
from gama.rundir import atomic_write

__all__ = ["evaluate"]


def evaluate(
    directory: str | Path,
    data_root: str | Path | None = None,
    rollouts: int = 5,
    state_episodes: int = 5,
    bc_steps: int = 3000,
    seed: int = 0,
    progress: bool = False,
    device: Any = None,
) -> dict[str, Any]:
    """The numbers ``gama evaluate`` prints, as a dict (also written to ``directory/evaluation.json``);
    ``directory`` may also name one of the saved alignment's files. The expert policies are cloned on ``device``
    (:func:`gama.devices.resolve_device`)."""
    if rollouts < 1 or state_episodes < 1 or bc_steps < 1:
        raise UsageError(
            f"rollouts, state_episodes and bc_steps must be >= 1, got {rollouts}, {state_episodes}, {bc_steps}"
        )
    directory = alignment_directory(directory)
    alignment = Alignment.load(directory)
    pair = get_pair(alignment.pair)
    x, y = pair.domains
    task_set = load_task_set(pair.name, root=data_root) if x.target_tasks else None
    targets = list(task_set.target) if task_set is not None else []
    bar = tqdm(total=(pair.ground_truth is not None) + len(targets), desc=f"evaluate {pair.name}", disable=not progress)
    result: dict[str, Any] = {"pair": pair.name, "alignment": alignment.info}
    if pair.ground_truth is not None:
        # The tasks the alignment was trained on (pen<->cart aligns on one of the pendulum's five).
        states = expert_states(pair, alignment.info["tasks"], episodes=state_episodes)
        result["state_map_error"] = state_map_error(alignment.map_states, pair, states)
        if pair.ground_truth.symmetries:
            result["state_map_error_up_to_symmetry"] = state_map_error(
                alignment.map_states, pair, states, up_to_symmetry=True
            )
        bar.update()
    if targets:
        seeds = [EVAL_SEED + 7919 + k for k in range(rollouts)]
        result["target"] = {}
        for task in targets:
            obs, act, _ = transitions(task_set.target[task][1])
            expert_policy = behavioral_cloning(obs, act, seed=seed, steps=bc_steps, device=device)
            env = x.make(task)
            result["target"][task] = {
                "gama_pa": mean_return(env, adapt_policy(alignment, expert_policy), seeds),
                "gama_true_expert": mean_return(env, adapt_policy(alignment, y.expert(task)), seeds),
                "self_expert": mean_return(env, x.expert(task), seeds),
            }
            env.close()
            bar.update()
    bar.close()
    text = json.dumps(result, indent=2, allow_nan=False)
    atomic_write(directory / "evaluation.json", lambda tmp: tmp.write_text(text))
    return result
