"""A learned alignment ``(f, g, f^-1)`` as a saved, loadable object (:class:`Alignment`) and its networks.

An :class:`Alignment` maps raw numpy observations and actions; its directory holds ``alignment.json``
(layout, config, the run's record, the weights' SHA-256) and ``alignment.pt`` (weights). :func:`gama.run.align`
makes one.
"""

from __future__ import annotations

import json
import os
import pickle
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from gama.networks import Affine, mlp
from gama.rundir import CheckpointError, atomic_write, check_sha256, content_sha256

__all__ = [
    "ALIGNMENT_FORMAT",
    "Alignment",
    "MeanMap",
    "StateMapNet",
    "TruthAlignment",
    "has_truth_alignment",
    "alignment_directory",
    "alignment_modules",
]

ALIGNMENT_FORMAT = "gama-alignment/1"


class StateMapNet(nn.Module):
    """Normalised observations of one domain -> normalised observations of another.

    A perceptron maps the agent entries; the goal entries are copied (in raw units), as the paper's
    reacher state maps do ("the statemap acts only on the non-goal dimensions").
    """

    def __init__(self, src: dict, dst: dict, src_norm: Affine, dst_norm: Affine, hidden: Sequence[int]):
        super().__init__()
        self.net = mlp(len(src["agent_dims"]), len(dst["agent_dims"]), hidden)
        src_goal, dst_goal = list(src["goal_dims"]), list(dst["goal_dims"])
        self.register_buffer("src_agent", torch.tensor(src["agent_dims"], dtype=torch.long))
        self.register_buffer("src_goal", torch.tensor(src_goal, dtype=torch.long))
        self.register_buffer("goal_scale", src_norm.scale[src_goal] / dst_norm.scale[dst_goal])
        self.register_buffer(
            "goal_shift", (src_norm.shift[src_goal] - dst_norm.shift[dst_goal]) / dst_norm.scale[dst_goal]
        )
        order = np.argsort(list(dst["agent_dims"]) + dst_goal)
        self.register_buffer("order", torch.as_tensor(order, dtype=torch.long))

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        goal = z[:, self.src_goal] * self.goal_scale + self.goal_shift
        return torch.cat([self.net(z[:, self.src_agent]), goal], dim=1)[:, self.order]


class MeanMap(nn.Module):
    """The mean of several maps' outputs: the averaged restarts' ``f`` (or ``g``) as one map."""

    def __init__(self, members: Sequence[nn.Module]):
        super().__init__()
        self.members = nn.ModuleList(members)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return torch.stack([m(z) for m in self.members]).mean(dim=0)


def alignment_modules(spec: dict, norms: dict[str, Affine] | None = None) -> nn.ModuleDict:
    """The modules an :class:`Alignment` holds; with ``norms=None``, placeholders for ``load_state_dict``.
    ``spec["members"]`` (default 1) is how many restarts' ``f`` and ``g`` are averaged."""
    # only the maps' layout is read from the config, so an alignment saved under other training options loads
    x, y, hidden = spec["self"], spec["expert"], tuple(spec["config"]["map_hidden"])
    if norms is None:
        norms = {
            "x_obs": Affine.identity(x["obs_dim"]),
            "y_obs": Affine.identity(y["obs_dim"]),
            "x_act": Affine.identity(x["act_dim"]),
            "y_act": Affine.identity(y["act_dim"]),
        }

    def maps(make):
        n = spec.get("members", 1)
        return make() if n == 1 else MeanMap([make() for _ in range(n)])

    return nn.ModuleDict(
        {
            **norms,
            "f": maps(lambda: StateMapNet(x, y, norms["x_obs"], norms["y_obs"], hidden)),
            "g": maps(lambda: mlp(y["act_dim"], x["act_dim"], hidden, squash=True)),
            "f_inv": StateMapNet(y, x, norms["y_obs"], norms["x_obs"], hidden),
        }
    )


class Alignment:
    """A learned MDP alignment ``(f, g)`` with ``f^-1``, mapping raw numpy observations and actions.

    ``map_states``: self observations (N, dim_x) -> expert observations (N, dim_y) (agent entries by
    ``f``, goal entries copied); ``map_actions``: expert actions -> self actions (``g``);
    ``inverse_map_states``: expert observations -> self observations (``f^-1``). One observation
    (a 1-D array) is accepted too. ``info`` holds the run's record (seed, best step, GAMA loss). ``f`` and ``g``
    may be the mean of several restarts' maps (:class:`MeanMap`; ``info["averaged_restarts"]`` says which).
    """

    def __init__(self, spec: dict, modules: nn.ModuleDict):
        self.spec, self.modules = spec, modules.eval()

    @property
    def pair(self) -> str:
        return self.spec["pair"]

    @property
    def info(self) -> dict[str, Any]:
        return self.spec["info"]

    def _apply(self, array: np.ndarray, dim: int, what: str, fn) -> np.ndarray:
        array = np.asarray(array, dtype=np.float32)
        single = array.ndim == 1
        batch = array[None] if single else array
        if batch.ndim != 2 or batch.shape[1] != dim:
            raise ValueError(f"{what} must have shape (N, {dim}) or ({dim},), got {array.shape}")
        device = next(self.modules.parameters()).device  # a run's maps while it trains may be on a GPU
        with torch.no_grad():
            out = fn(torch.as_tensor(batch, device=device)).cpu().numpy()
        return out[0] if single else out

    def map_states(self, obs_x: np.ndarray) -> np.ndarray:
        m = self.modules
        return self._apply(
            obs_x,
            self.spec["self"]["obs_dim"],
            "self observations",
            lambda t: m["y_obs"].denormalize(m["f"](m["x_obs"].normalize(t))),
        )

    def map_actions(self, act_y: np.ndarray) -> np.ndarray:
        m = self.modules
        return self._apply(
            act_y,
            self.spec["expert"]["act_dim"],
            "expert actions",
            lambda t: m["x_act"].denormalize(m["g"](m["y_act"].normalize(t))),
        )

    def inverse_map_states(self, obs_y: np.ndarray) -> np.ndarray:
        m = self.modules
        return self._apply(
            obs_y,
            self.spec["expert"]["obs_dim"],
            "expert observations",
            lambda t: m["x_obs"].denormalize(m["f_inv"](m["y_obs"].normalize(t))),
        )

    def save(self, directory: str | os.PathLike) -> None:
        """Write ``alignment.pt`` (weights) and ``alignment.json`` (layout, config, record and the weights'
        SHA-256, checked by :meth:`load`), each atomically."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        weights = self.modules.state_dict()
        spec = {**self.spec, "weights_sha256": content_sha256(weights)}
        atomic_write(directory / "alignment.pt", lambda p: torch.save(weights, p))
        atomic_write(directory / "alignment.json", lambda p: Path(p).write_text(json.dumps(spec, indent=2)))

    @classmethod
    def load(cls, directory: str | os.PathLike) -> Alignment:
        """Read an alignment written by :meth:`save` (or by a finished :func:`align` run directory), named by its
        directory or by one of its two files; weights that do not match their recorded SHA-256, or whose SHA-256 record
        is missing, are refused (:class:`CheckpointError`)."""
        directory = alignment_directory(directory)
        spec_path, weights_path = directory / "alignment.json", directory / "alignment.pt"
        for path in (spec_path, weights_path):
            if not path.is_file():
                raise CheckpointError(f"{path} is missing: {directory} holds no saved alignment (did the run finish?)")
        try:
            spec = json.loads(spec_path.read_text())
            weights = torch.load(weights_path, map_location="cpu", weights_only=True)
            check_sha256(
                weights,
                spec.pop("weights_sha256", None),
                weights_path,
                "rerun the `gama align` command that made it (it saves it again from its checkpoint) or restore a copy",
            )
            _check_finite(weights, weights_path)
            _check_tasks(spec, spec_path)
            modules = alignment_modules(spec)
            modules.load_state_dict(weights)
        except CheckpointError:
            raise
        except Exception as exc:  # json, torch.load and load_state_dict raise many types on a damaged file
            if unsafe_pickle(exc):
                raise CheckpointError(
                    f"{weights_path} holds more than tensors and plain values and is not loaded (loading it could "
                    "run code); rerun the `gama align` command that made it or restore a copy"
                ) from exc
            raise CheckpointError(f"cannot load the alignment in {directory}: {load_error(exc)}") from exc
        if spec.get("format") != ALIGNMENT_FORMAT:
            raise CheckpointError(f"{spec_path} has format {spec.get('format')!r}, expected {ALIGNMENT_FORMAT!r}")
        return cls(spec, modules)


def unsafe_pickle(exc: BaseException) -> bool:
    """Whether ``exc`` is torch.load's ``weights_only`` refusal of a file that holds objects (a global other than
    tensors and plain values), as opposed to a damaged file, which torch reports in the same exception type."""
    return isinstance(exc, pickle.UnpicklingError) and "Unsupported global" in str(exc)


def load_error(exc: BaseException) -> str:
    """``exc`` in one line for a message: torch's several-line ``weights_only`` text cut to its cause (e.g.
    "Unsupported operand 110" for a damaged file), any other error's text with its lines joined."""
    text = str(exc)
    if isinstance(exc, pickle.UnpicklingError) and "WeightsUnpickler error:" in text:
        cause = text.split("WeightsUnpickler error:", 1)[1].strip().split("\n", 1)[0].strip()
        return f"{type(exc).__name__}: {cause or 'the file is not a valid torch file'}"
    return f"{type(exc).__name__}: {' '.join(text.split())}"


def _check_finite(weights: Any, path: Path) -> None:
    """Refuse weights holding NaN or infinity: a map with them makes NaN states, which crash the experts later."""
    if not isinstance(weights, dict):
        raise CheckpointError(f"{path} is not a dict of tensors; rerun the `gama align` command that made it")
    for name, value in weights.items():
        if isinstance(value, torch.Tensor) and value.is_floating_point() and not bool(torch.isfinite(value).all()):
            raise CheckpointError(
                f"{path}: {str(name)[:80]} holds NaN or infinite values (a diverged or altered alignment); rerun "
                "the `gama align` command that made it or restore a copy"
            )


def _check_tasks(spec: Any, path: Path) -> None:
    """Refuse an ``info.tasks`` that is not a non-empty list of distinct task names (strings)."""
    info = spec.get("info") if isinstance(spec, dict) else None
    if not isinstance(info, dict) or "tasks" not in info:
        return  # an alignment without the record (not written by `gama align`) names no tasks
    tasks = info["tasks"]
    names = isinstance(tasks, list) and all(isinstance(t, str) and t.strip() for t in tasks)
    if not names or not tasks or len(set(tasks)) != len(tasks):
        raise CheckpointError(
            f"{path}: info.tasks is {json.dumps(tasks)[:80]}, not a non-empty list of distinct task names; rerun the "
            "`gama align` command that made it or restore a copy"
        )


def alignment_directory(path: str | os.PathLike) -> Path:
    """The directory of a saved alignment named by the directory or by one of its files (``alignment.json``,
    ``alignment.pt``), as a user may name either."""
    path = Path(path)
    return path.parent if path.name in ("alignment.json", "alignment.pt") and path.is_file() else path


class TruthAlignment:
    """A pair's exact ground truth in the place of a learned alignment: ``f`` and ``f^-1`` its state matrix on the
    agent entries (the goal entries copied, as :class:`StateMapNet` does), ``g`` its action map. What a perfect
    alignment gives GAMA-PA and GAMA-DA (:mod:`gama.adapt`), for the pairs whose ground truth is linear on the
    expert's agent entries and maps actions (pen↔pen, the reacher views, reach2-dyn)."""

    def __init__(self, pair: str):
        from gama.domains import get_pair

        resolved = get_pair(pair)
        truth, (x, y) = resolved.ground_truth, resolved.domains
        if (
            truth is None
            or truth.state_matrix is None
            or truth.action_map is None
            or tuple(truth.state_dims) != tuple(y.agent_dims)
            or len(x.agent_dims) != len(y.agent_dims)
            or len(x.goal_dims) != len(y.goal_dims)
        ):
            raise ValueError(
                f"{resolved.name} has no ground truth that is a linear map of the agent entries with an "
                "action map: TruthAlignment needs one (see `gama envs`)"
            )
        self.pair, self.truth = resolved.name, truth
        self.dims = {"x": (list(x.agent_dims), list(x.goal_dims)), "y": (list(y.agent_dims), list(y.goal_dims))}
        self.inverse = np.linalg.inv(truth.state_matrix)

    def _map(self, obs: np.ndarray, src: str, dst: str, agent_map) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float64)
        (_, src_goal), (dst_agent, dst_goal) = self.dims[src], self.dims[dst]
        out = np.zeros(obs.shape[:-1] + (len(dst_agent) + len(dst_goal),))
        out[..., dst_agent] = agent_map(obs)
        out[..., dst_goal] = obs[..., src_goal]
        return out

    def map_states(self, obs: np.ndarray) -> np.ndarray:
        """``f``: self observations to expert ones."""
        return self._map(obs, "x", "y", self.truth.state_map)

    def inverse_map_states(self, obs: np.ndarray) -> np.ndarray:
        """``f^-1``: expert observations to self ones."""
        return self._map(obs, "y", "x", lambda o: o[..., self.dims["y"][0]] @ self.inverse.T)

    def map_actions(self, act: np.ndarray) -> np.ndarray:
        """``g``: expert actions to self ones."""
        return self.truth.action_map(np.asarray(act, dtype=np.float64))


def has_truth_alignment(pair: str) -> bool:
    """Whether ``pair`` has a :class:`TruthAlignment` (a linear ground truth on the agent entries with an
    action map)."""
    try:
        TruthAlignment(pair)
    except ValueError:
        return False
    return True
