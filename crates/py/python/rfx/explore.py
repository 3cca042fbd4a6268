"""Exploration runs from Python: ``rfx.explore`` and ``rfx.compare``.

    result = rfx.explore(env="pendulum", strategy="opax", episodes=10, seed=0, log="run.mcap")
    result.max_sigma("reference")      # per episode, max Σ_j σ_ep on the reference set
    result.returns("swing-up")         # per episode, NaN where the task was not evaluated
    result.model_error("reference")    # per episode, mean Σ_j |μ_j − Δs_j| against the truth
    result.coverage("reference")       # how often μ ± βασ_ep held the true Δs
    result.model.predict(X)            # the fitted model
    result.to_pandas()                 # one row per episode and evaluation set

``env`` is a built-in name (``"pendulum"``, ``"cartpole"``, ``"arm"``), an ``rfx.envs`` environment
(with its settings), a Gymnasium id (``"Pendulum-v1"``) or any Gymnasium environment with a
bounded continuous ``Box`` action space. Settings not given as arguments come from the preset
of ``rfx explore`` (for a Gymnasium environment, the foreign-system preset: the same planner
and model, the look-ahead scaled to its time step, episodes as long as its step limit);
``config`` (a dict, or a TOML file as ``rfx explore --config`` reads) and
``**options`` (the same keys, e.g. ``mpc={"icem": {"horizon": 10}}``) override it.
"""

from __future__ import annotations

import contextlib
import inspect
import json
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from rfx import _rfx
from rfx._settings import log_path as _log_path
from rfx._settings import settings_json
from rfx.logs import _coverage, _episode_error, _error_set_names, _model_error
from rfx.models import Model
from rfx.tasks import Task, shipped

__all__ = ["explore", "compare", "ExploreResult", "Comparison", "explorer_config"]

EVAL_POINTS = 2000
#: Transitions drawn from each run for :meth:`Comparison.cross_evaluation`.
CROSS_POINTS = 1000
# Stream of the cross-evaluation's draws.
_CROSS_STREAM = 0x63726F73  # "cros"


@dataclass
class ExploreResult:
    """What a run learned, episode by episode, and the model it ended with."""

    env: str
    config: dict
    episodes: list[dict]
    seconds: float
    log: Path | None
    model: Model | None = field(repr=False, default=None)
    #: ``{set: (max, mean)}`` of Σ_j σ_ep,j before any data (the untrained model, in raw
    #: units): the point the reference's curves start from.
    before_any_data: dict = field(default_factory=dict)
    #: The transitions the model was trained on, ``(inputs (n, d_obs + d_act), targets Δs
    #: (n, d_obs))``: those the run collected but the calibration's held-out ones (for a run
    #: that stopped, with those of the episode it stopped in).
    data: tuple | None = field(repr=False, default=None)

    @property
    def strategy(self) -> str:
        return self.config["strategy"]

    @property
    def seed(self) -> int:
        return int(self.config["seed"])

    def episode(self) -> np.ndarray:
        return np.array([m["episode"] for m in self.episodes], dtype=int)

    def train_size(self) -> np.ndarray:
        return np.array([m["train_size"] for m in self.episodes], dtype=int)

    def set_names(self) -> list[str]:
        return [u[0] for u in self.episodes[0]["uncertainty"]] if self.episodes else []

    def task_names(self) -> list[str]:
        names: list[str] = []
        for m in self.episodes:
            for name, _ in m["zero_shot"]:
                if name not in names:
                    names.append(name)
        return names

    def max_sigma(self, evaluation_set: str = "reference", *, normalized: bool = False) -> np.ndarray:
        """Per episode, the max over the set of ``Σ_j σ_ep,j`` in raw Δs units (the reference
        implementation's metric); with ``normalized=True`` the per-output relative form
        ``Σ_j σ_ep,j / std_j`` (``std_j``: output ``j``'s standard deviation over the training
        targets), which is not the reference's metric."""
        return self._sigma(evaluation_set, 1, normalized)

    def mean_sigma(self, evaluation_set: str = "reference", *, normalized: bool = False) -> np.ndarray:
        """Per episode, the mean over the set of ``Σ_j σ_ep,j`` (see :meth:`max_sigma`)."""
        return self._sigma(evaluation_set, 2, normalized)

    def _sigma(self, name: str, k: int, normalized: bool = False) -> np.ndarray:
        if name not in self.set_names():
            raise KeyError(f"no evaluation set '{name}'; this run has {self.set_names()}")
        key = "uncertainty_normalized" if normalized else "uncertainty"
        # NaN for episodes of older results that did not measure the normalised form.
        return np.array(
            [next((u[k] for u in m.get(key, []) if u[0] == name), np.nan) for m in self.episodes]
        )

    def error_set_names(self) -> list[str]:
        """The sets the model was measured against the truth on: the evaluation sets with true
        transitions (a built-in system's ``reference`` and ``wide``; a Gymnasium
        environment's ``eval`` when it has targets: ``eval_targets``, or the default set of
        visited states), then the zero-shot tasks
        evaluated (on the transitions their controllers visited)."""
        return _error_set_names(self.episodes)

    def model_error(self, set: str = "reference", stat: str = "mean",
                    per_dim: bool = False) -> np.ndarray:
        """Per episode, the ``stat`` (``"max"`` or ``"mean"``) over the set's points of the
        model's error ``Σ_j |μ_j − Δs_j|`` against the true transitions; NaN in episodes
        without it (a task not evaluated that episode). ``per_dim=True``: episodes × d, the
        mean ``|μ_j − Δs_j|`` per output. A ``KeyError`` for a set never measured."""
        return _model_error(self.episodes, set, stat, per_dim, f"this {self.env} run")

    def coverage(self, set: str = "reference", per_dim: bool = False) -> np.ndarray:
        """Per episode, the fraction of the set's points whose true ``Δs`` lies inside the
        calibrated interval ``μ_j ± β α_j σ_ep,j`` in every output at once (``per_dim=True``:
        episodes × d, per output); NaN in episodes without it."""
        return _coverage(self.episodes, set, per_dim, f"this {self.env} run")

    def returns(self, task: str) -> np.ndarray:
        """Per episode, the zero-shot return of ``task``; NaN where it was not evaluated."""
        if task not in self.task_names():
            raise KeyError(f"no task '{task}' was evaluated; this run has {self.task_names()}")
        return np.array(
            [dict(m["zero_shot"]).get(task, np.nan) for m in self.episodes], dtype=float
        )

    def violations(self) -> np.ndarray | None:
        """Per episode, the real steps that broke a ``mpc.safety`` constraint; ``None`` for a
        run without one."""
        if not self.episodes or self.episodes[0].get("violations") is None:
            return None
        return np.array([m["violations"] for m in self.episodes], dtype=int)

    def interventions(self) -> np.ndarray | None:
        """Per episode, the steps whose action the ``mpc.safety.filter`` changed (-1 for the
        random first episode, which has no model to filter with); ``None`` without a filter."""
        values = [m.get("interventions") for m in self.episodes]
        if all(v is None for v in values):
            return None
        return np.array([-1 if v is None else v for v in values], dtype=int)

    def alpha(self) -> np.ndarray:
        """Per episode, the calibration scale per output dimension."""
        return np.array([m["alpha"] for m in self.episodes])

    def timings(self) -> dict[str, np.ndarray]:
        """Per episode, seconds planning, fitting, measuring σ on the evaluation sets
        (``evaluation_seconds``), solving the zero-shot tasks, in the event handler (logging,
        ``event_seconds``), and the whole episode (``seconds``; 0 in logs from before rfx
        measured it)."""
        keys = ("plan_seconds", "fit_seconds", "evaluation_seconds", "zero_shot_seconds",
                "event_seconds", "seconds")
        return {k: np.array([m.get(k, 0.0) for m in self.episodes]) for k in keys}

    def to_pandas(self):
        """One row per episode and evaluation set (the CLI's CSV columns, tasks by name)."""
        import pandas as pd

        rows = []
        for m in self.episodes:
            tasks = dict(m["zero_shot"])
            for name, mx, mean in m["uncertainty"] or [("", np.nan, np.nan)]:
                # Against the truth, where the set has it (NaN otherwise), as the CLI's CSV.
                error = _episode_error(m, name)
                row = {
                    "env": self.env,
                    "strategy": self.strategy,
                    "model": self.config["model"]["kind"],
                    "seed": self.seed,
                    "episode": m["episode"],
                    "train_size": m["train_size"],
                    "set": name,
                    "max_sigma": mx,
                    "mean_sigma": mean,
                    "information_gain": m["information_gain"],
                    "plan_seconds": m["plan_seconds"],
                    "fit_seconds": m["fit_seconds"],
                    "zero_shot_seconds": m["zero_shot_seconds"],
                    "evaluation_seconds": m.get("evaluation_seconds", 0.0),
                    "event_seconds": m.get("event_seconds", 0.0),
                    "episode_seconds": m.get("seconds", 0.0),
                    "max_error": np.nan if error is None else error["max"],
                    "mean_error": np.nan if error is None else error["mean"],
                    "coverage": np.nan if error is None else error["coverage_joint"],
                }
                for t in self.task_names():
                    row[t] = tasks.get(t, np.nan)
                rows.append(row)
        return pd.DataFrame(rows)

    def summary(self) -> str:
        last = self.episodes[-1] if self.episodes else None
        if last is None:
            return f"{self.env} {self.strategy}: no episodes"
        parts = [f"{self.env} {self.strategy} seed {self.seed}: {len(self.episodes)} episodes"]
        for name, mx, _ in last["uncertainty"]:
            parts.append(f"{name} max σ {mx:.4f}")
        for name, ret in last["zero_shot"]:
            parts.append(f"{name} {ret:.1f}")
        parts.append(f"{self.seconds:.1f} s")
        return ", ".join(parts)


@dataclass
class Comparison:
    """Several runs (strategies × seeds)."""

    results: list[ExploreResult]

    def to_pandas(self):
        import pandas as pd

        return pd.concat([r.to_pandas() for r in self.results], ignore_index=True)

    def by_strategy(self) -> dict[str, list[ExploreResult]]:
        out: dict[str, list[ExploreResult]] = {}
        for r in self.results:
            out.setdefault(r.strategy, []).append(r)
        return out

    def cross_evaluation(self, points_per_run: int = CROSS_POINTS, seed: int = 0):
        """Every run's final model against the true transitions the *other* strategies' runs
        collected, so that no strategy is judged only on its own kind of data.

        From each run, ``points_per_run`` of its transitions are drawn (all of them when it
        has fewer; seeded by ``seed`` and the run's position). A run's model is measured on
        the pool of every run of each other strategy (all seeds), one row per (run, other
        strategy), and on all of them together (``on = "pooled"``). Returns a DataFrame with
        ``strategy, seed, on, points, mean_error`` (the mean over the pool's points of
        ``Σ_j |μ_j − Δs_j|``, the metric of :meth:`ExploreResult.model_error`) and
        ``max_error``."""
        import pandas as pd

        if isinstance(points_per_run, bool) or not isinstance(points_per_run, int) \
                or points_per_run < 1:
            from rfx.errors import ConfigError

            raise ConfigError(
                f"cross_evaluation: points_per_run = {points_per_run!r}: expected an integer ≥ 1")
        strategies = list(self.by_strategy())
        if len(strategies) < 2:
            from rfx.errors import ConfigError

            raise ConfigError(
                f"cross_evaluation: the comparison has one strategy ({strategies}); it needs "
                "at least two, each measured on the others' data")
        pools: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {s: [] for s in strategies}
        for i, r in enumerate(self.results):
            if r.data is None or len(r.data[0]) == 0:
                continue
            x, y = r.data
            rng = np.random.default_rng([_CROSS_STREAM, seed, i])
            if len(x) > points_per_run:
                keep = np.sort(rng.choice(len(x), size=points_per_run, replace=False))
                x, y = x[keep], y[keep]
            pools[r.strategy].append((x, y))
        rows = []
        for r in self.results:
            others = [s for s in strategies if s != r.strategy and pools[s]]
            if r.model is None or not others:
                continue
            parts = {s: (np.concatenate([p[0] for p in pools[s]]),
                         np.concatenate([p[1] for p in pools[s]])) for s in others}
            parts["pooled"] = (np.concatenate([parts[s][0] for s in others]),
                               np.concatenate([parts[s][1] for s in others]))
            for on, (x, y) in parts.items():
                error = np.abs(r.model.predict(x).mean - y).sum(axis=1)
                rows.append({"strategy": r.strategy, "seed": r.seed, "on": on,
                             "points": len(x), "mean_error": float(error.mean()),
                             "max_error": float(error.max())})
        return pd.DataFrame(rows, columns=["strategy", "seed", "on", "points", "mean_error",
                                           "max_error"])


def explorer_config(env: Any = "pendulum", **options: Any) -> dict:
    """The settings a run on ``env`` would use: its preset with ``options`` merged over it
    (``config=`` a dict or TOML file first, as in :func:`explore`). For a Gymnasium
    environment (an id or an instance) that is the foreign-system preset at its time step."""
    return json.loads(_settings_json(env, _layers(options.pop("config", None), options)))


def _settings_json(env: Any, layers: list) -> str:
    """The checked settings of a run on ``env`` with ``layers``, as JSON; an environment
    made here from its id is closed again."""
    native_env = _builtin(env)
    if native_env is not None:
        return _rfx.explorer_config(native_env.kind, layers)
    gym_env = _gym(env)
    try:
        return _rfx.explorer_config(None, layers, _dt(gym_env), _episode_steps(gym_env))
    finally:
        if gym_env is not env:
            gym_env.close()


def explore(
    *,
    env: Any = "pendulum",
    strategy: str | None = None,
    model: str | None = None,
    episodes: int | None = None,
    steps: int | None = None,
    seed: int | None = None,
    log: str | os.PathLike | None = None,
    progress: bool = True,
    config: dict | str | os.PathLike | None = None,
    eval_inputs: Any = None,
    eval_targets: Any = None,
    tasks: Sequence[Task] | None = None,
    **options: Any,
) -> ExploreResult:
    """Runs reward-free exploration and returns its per-episode metrics and final model.

    ``strategy`` (``opax``, ``orx``, ``mean``, ``pets``, ``random``, ``hucrl``), ``model``
    (``ensemble``, ``gp``, ``sparse-gp``), ``episodes``, ``steps`` and ``seed`` override
    ``config`` when given. ``hucrl`` (H-UCRL) is the baseline that explores for one task: it
    plans the reward of the zero-shot task named by the setting ``exploration_task``
    (``rfx.explore(strategy="hucrl", exploration_task="keep-down")``), optimistically over
    the hallucinated η; the other strategies are reward-free and take no task. ``log`` (a ``str`` or ``os.PathLike``) writes the run's MCAP log
    there (``rfx inspect``, ``rfx.logs.load``); ``None`` or ``False`` writes none.
    ``progress=False`` silences the progress bar. Ctrl-C stops the run between steps (the
    log keeps what was done) and raises ``KeyboardInterrupt``. A run that stops after
    finishing episodes (Ctrl-C, an engine error, an exception of the environment's own)
    raises with them on the exception: ``e.result`` is the :class:`ExploreResult` of the
    episodes done, with the model fitted after the last of them.

    For a Gymnasium environment, ``eval_inputs`` (n × (d_obs + d_act)) is where uncertainty is
    measured, as the set ``"eval"``; ``eval_targets`` (n × d_obs), the true ``Δs = s' − s`` of
    each row of ``eval_inputs``, makes every episode measure the model against them too
    (:meth:`ExploreResult.model_error`, :meth:`ExploreResult.coverage`); with ``eval_inputs``
    alone only σ is measured. Given neither, the set is held-out visited states with their
    truth, from a mix of behaviours so that no explorer is judged on its own kind of data: a
    separate instance of the environment, ``gymnasium.make(env.spec)`` (the caller's ``env``,
    its state and random generators are not touched), runs whole episodes seeded from the
    run's ``seed``, in turn of uniform random actions, bang-bang actions switching each
    dimension with probability 0.1 per step, and random walks (steps of 0.2 × the box's
    half-width), until it has a third of 2000 transitions of each (or has taken 40 000
    steps, for an environment whose episodes end at once), and draws a third from each
    (``EVAL_BEHAVIOURS``); their ``(obs, action)`` are the inputs and their ``obs' − obs``
    the targets (transitions that end an episode are left out, so that no reset counts as a
    step). Changes made to ``env`` outside its spec (attributes set on the
    instance, wrappers that do not record their arguments) are not in that instance. When no
    instance can be made (no ``spec``, or ``make`` fails), it falls back to 2000 uniform points
    of the observation and action boxes, with no truth, and warns: uniform points of the box
    need not be states the environment can be in (for Pendulum-v1, whose observation is
    ``(cos θ, sin θ, θ̇)``, almost none are, since cos² + sin² ≠ 1 off the circle), so pass
    ``eval_inputs``/``eval_targets`` of states it visits. A built-in system measures both on
    its own sets (``reference``, ``wide``) and takes neither.

    ``tasks`` (for a Gymnasium environment) are the zero-shot tasks, :class:`rfx.Task`
    rewards written in Python (:mod:`rfx.tasks`), solved on the model after every
    ``zero_shot_every``-th episode and the last, each on a separate instance of the
    environment; not given, those rfx ships for the environment (:func:`rfx.tasks.shipped`:
    Reacher, Swimmer, HalfCheetah, InvertedPendulum), ``[]`` for none. A built-in system has
    its own tasks and takes none.
    """
    log_path = _log_path(log)
    layers = _run_layers(config, options, strategy, model, episodes, steps, seed)

    native_env = _builtin(env)
    if native_env is not None:
        for name, value in (("eval_inputs", eval_inputs), ("eval_targets", eval_targets)):
            if value is not None:
                # Ignoring it would report errors on other points than the caller's.
                raise TypeError(
                    f"{name}: only for a Gymnasium environment; the built-in {native_env.kind} "
                    "measures σ and the model's error on its own evaluation sets "
                    "(reference, wide)"
                )
        if tasks is not None:
            raise TypeError(
                f"tasks: only for a Gymnasium environment; the built-in {native_env.kind} has "
                "its own zero-shot tasks"
            )
        with _partial_result():
            run = _rfx.explore_builtin(native_env, layers, log_path, progress)
    else:
        gym_env = _gym(env)
        obs_low, obs_high, act_low, act_high = _box_bounds(gym_env)
        dt = _dt(gym_env)
        episode_steps = _episode_steps(gym_env)
        # eval_targets alone is refused by the engine: it has no points to belong to.
        if eval_inputs is None and eval_targets is None:
            effective = json.loads(_rfx.explorer_config(None, layers, dt, episode_steps))
            eval_inputs, eval_targets = _default_eval_set(
                gym_env, obs_low, obs_high, act_low, act_high, int(effective["seed"])
            )
        task_list, task_envs = _task_specs(gym_env, tasks)
        with _partial_result(), _closing(task_envs):
            run = _rfx.explore_python(
                gym_env,
                _gym_name(gym_env),
                (obs_low.tolist(), obs_high.tolist()),
                (act_low.tolist(), act_high.tolist()),
                dt,
                layers,
                eval_inputs,
                eval_targets,
                log_path,
                progress,
                episode_steps,
                task_list,
            )
    return _result(run)


def _run_layers(config, options, strategy, model, episodes, steps, seed) -> list:
    """:func:`explore`'s settings layers: ``config``, then ``options``, then the arguments
    given. Arguments left at None keep the config's value, else the preset's (opax,
    ensemble, 10 episodes of 200 steps, seed 0)."""
    arguments: dict = {
        k: v
        for k, v in (("strategy", strategy), ("episodes", episodes), ("steps", steps),
                     ("seed", seed))
        if v is not None
    }
    if model is not None:
        arguments["model"] = {"kind": model}
    return _layers(config, options, arguments)


def _check_settings(job: dict) -> None:
    """Raises the :class:`rfx.ConfigError` the run of ``job`` (:func:`explore`'s keywords)
    would raise when it starts, without running it."""
    given = inspect.signature(explore).bind(**job).arguments
    named = (given.get(k) for k in ("strategy", "model", "episodes", "steps", "seed"))
    _settings_json(job["env"], _run_layers(given.get("config"), given.get("options", {}),
                                           *named))


def _task_specs(env, tasks):
    """The engine's ``(name, reward, system_reward, env)`` of each task, and the environments
    made for them (closed after the run)."""
    import gymnasium as gym
    from rfx.errors import ConfigError

    chosen = shipped(_gym_name(env)) if tasks is None else tasks
    if isinstance(chosen, Task):
        chosen = [chosen]
    specs, made = [], []
    for task in chosen:
        if not isinstance(task, Task):
            raise TypeError(f"tasks: expected rfx.Task objects, got {type(task).__name__}")
        if task.env is None:
            twin, why = _separate_instance(env)
            if twin is None:
                raise ConfigError(
                    f"task '{task.name}': needs an environment to run on and {why}; pass "
                    "rfx.Task(..., env=) an instance in the task's start configuration"
                )
            made.append(twin)
        elif isinstance(task.env, str):
            twin = _gym(task.env)
            made.append(twin)
        else:
            twin = task.env
        if (twin.observation_space.shape != env.observation_space.shape
                or twin.action_space.shape != env.action_space.shape):
            raise ConfigError(
                f"task '{task.name}': its environment's spaces {twin.observation_space.shape}, "
                f"{twin.action_space.shape} are not the explored one's "
                f"{env.observation_space.shape}, {env.action_space.shape}"
            )
        if not isinstance(twin.action_space, gym.spaces.Box):
            raise ConfigError(f"task '{task.name}': its environment's actions must be a Box")
        specs.append((task.name, task.reward, task.returns == "env", twin))
    return specs, made


@contextlib.contextmanager
def _closing(envs):
    try:
        yield
    finally:
        for e in envs:
            e.close()


def _result(run) -> "ExploreResult":
    return ExploreResult(
        env=run.env,
        config=json.loads(run.config_json),
        episodes=json.loads(run.metrics_json),
        seconds=run.seconds,
        log=None if run.log is None else Path(run.log),
        model=Model._wrap(run.model()),
        before_any_data={s: (mx, mn) for s, mx, mn in run.before_any_data},
        data=run.data(),
    )


@contextlib.contextmanager
def _partial_result():
    """A run that stops after finishing episodes raises with them as ``result``, an
    :class:`ExploreResult` of the episodes done (the engine hands them over as ``run``)."""
    try:
        yield
    except BaseException as e:
        run = getattr(e, "run", None)
        if isinstance(run, _rfx.Run):
            e.result = _result(run)
            del e.run
        raise


def compare(
    *,
    env: str = "pendulum",
    strategies: Sequence[str] = ("opax", "orx", "mean", "pets", "random"),
    seeds: int | Iterable[int] = 3,
    processes: int | None = None,
    log_dir: str | os.PathLike | None = None,
    backend: str = "local",
    address: str | None = None,
    **kwargs: Any,
) -> Comparison:
    """Runs every strategy on every seed, in parallel over ``processes`` worker processes
    (default: the CPU count), with the other arguments of :func:`explore`. With
    ``backend="ray"`` each run is instead a one-CPU Ray task on the cluster at ``address``
    (as in :func:`rfx.sweep`; ``processes`` then caps the tasks in flight, and ``log_dir``
    must be a directory every node reaches). ``env`` must be a name (built-in or Gymnasium
    id) so workers can build it. Results come back in strategy-then-seed order whatever the
    scheduling; each run is deterministic, the same bits on either backend. An
    ``exploration_task`` (a keyword or in ``config``) is given to the strategies that plan a
    task (``hucrl``) only, so that one comparison can hold both kinds, as ``rfx compare``.
    Every strategy's settings are checked before any run starts (:class:`rfx.ConfigError`).
    Every run is then tried; if any fails, the first failure is raised with the runs that
    finished as its ``comparison``.
    """
    if not isinstance(env, str):
        raise TypeError("compare: env must be a name (built-in or Gymnasium id) for the workers")
    if backend not in ("local", "ray"):
        from rfx.errors import ConfigError

        raise ConfigError(f"compare: backend = {backend!r}: expected one of local, ray")
    if address is not None and backend != "ray":
        from rfx.errors import ConfigError

        raise ConfigError(f"compare: address = {address!r} is for backend = 'ray'")
    if isinstance(strategies, str):
        strategies = [s for s in strategies.split(",") if s]
    strategies = list(strategies)
    if not strategies:
        from rfx.errors import ConfigError

        raise ConfigError("compare: strategies = []: expected at least one strategy")
    if isinstance(seeds, bool) or not isinstance(seeds, int) and not hasattr(seeds, "__iter__"):
        raise TypeError(
            f"compare: seeds: expected a count (int) or an iterable of seeds, got {seeds!r}"
        )
    seed_list = list(range(seeds)) if isinstance(seeds, int) else list(seeds)
    if not seed_list:
        from rfx.errors import ConfigError

        raise ConfigError(f"compare: seeds = {seeds!r}: expected at least one seed")
    if _log_path(kwargs.get("log")) is not None:
        # One path for every run would be one log for the first and an error for the rest.
        raise TypeError("compare: log= names one file; pass log_dir= (one log per run in it)")
    if log_dir is not None:
        log_dir = _log_path(log_dir, "log_dir")
    jobs = []
    for strategy in strategies:
        for seed in seed_list:
            job = dict(kwargs, env=env, strategy=strategy, seed=seed, progress=False)
            if strategy not in _rfx.task_strategies():
                # A keyword layer over ``config``: a reward-free strategy takes no task.
                job["exploration_task"] = None
            if log_dir is not None:
                job["log"] = str(Path(log_dir).absolute() / f"{env}_{strategy}_s{seed}.mcap")
            jobs.append(job)
    # A strategy whose settings cannot run fails now, before the other runs are spent.
    for strategy in strategies:
        _check_settings(next(j for j in jobs if j["strategy"] == strategy))
    if backend == "ray":
        return _gathered(_compare_on_ray(jobs, address, processes))
    workers = processes or os.cpu_count() or 1
    if workers <= 1 or len(jobs) <= 1:
        return _gathered([_settled(lambda: _explore_job(job)) for job in jobs])
    # Spawned, not forked: the engine's thread pool must not be copied mid-flight.
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        futures = [pool.submit(_explore_job, job) for job in jobs]
        return _gathered([_settled(f.result) for f in futures])


def _settled(call):
    """``call()``'s result, or the exception it raised, which :func:`_gathered` raises."""
    try:
        return call()
    except Exception as e:
        return e


def _gathered(outcomes: list) -> Comparison:
    """The comparison of every run, or, when some failed, the first failure raised with the
    runs that finished as ``comparison`` (in job order): one bad run loses no other."""
    failures = [o for o in outcomes if isinstance(o, Exception)]
    if not failures:
        return Comparison(outcomes)
    first = failures[0]
    first.comparison = Comparison([o for o in outcomes if not isinstance(o, Exception)])
    raise first


def _explore_job(job: dict) -> ExploreResult:
    return explore(**job)


def _compare_on_ray(jobs: list[dict], address: str | None, cap: int | None):
    from rfx._sweep import _ray, connect_ray

    ray = _ray()
    disconnect = connect_ray(address, cap)
    try:
        task = ray.remote(_explore_job).options(
            num_cpus=1, max_retries=2, retry_exceptions=False,
            runtime_env={"env_vars": {"RAYON_NUM_THREADS": "1"}})
        outcomes: list = [None] * len(jobs)
        pending: dict = {}
        for i, job in enumerate(jobs):
            while cap is not None and len(pending) >= cap:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    outcomes[pending.pop(ref)] = _settled(lambda: _ray_result(ray, ref))
            pending[task.remote(job)] = i
        for ref, i in pending.items():
            outcomes[i] = _settled(lambda: _ray_result(ray, ref))
        return outcomes
    finally:
        disconnect()


def _ray_result(ray, ref):
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as e:
        # A run's own error (a bad setting, say) as the same exception as on one machine.
        if isinstance(e.cause, Exception):
            raise e.cause from None
        raise


def _layers(config: Any, *dicts: dict) -> list[tuple[str, str, str]]:
    """Settings layers for the engine's one merge, in order: ``config`` (a dict, or a TOML
    file the engine reads), then each non-empty dict of keyword arguments."""
    layers: list[tuple[str, str, str]] = []
    if isinstance(config, dict):
        layers.append(("config", "json", settings_json("config", config)))
    elif isinstance(config, (str, os.PathLike)):
        path = os.fsdecode(os.fspath(config))
        layers.append((path, "toml-file", path))
    elif config is not None:
        raise TypeError(
            "config: expected a dict of settings or the path of a TOML file, "
            f"got {type(config).__name__}"
        )
    for i, d in enumerate(dicts):
        if d:
            source = "keyword arguments" if i == 0 else "arguments"
            layers.append((source, "json", settings_json(source, d)))
    return layers


def _builtin(env: Any):
    from rfx.envs import _RfxEnv

    if isinstance(env, str):
        from rfx.errors import ConfigError

        # Any name the engine parses (its aliases too: "cart-pole", "reacher"); anything
        # else is a Gymnasium id.
        try:
            return _rfx.Env(env)
        except ConfigError:
            return None
    base = getattr(env, "unwrapped", env)
    if isinstance(base, _RfxEnv):
        return _rfx.Env(base.kind, base.native.config_json())
    return None


def _gym(env: Any):
    import gymnasium as gym

    if isinstance(env, str):
        try:
            return gym.make(env)
        except gym.error.Error as e:
            from rfx.errors import ConfigError

            raise ConfigError(
                f"unknown environment '{env}': not built in ({', '.join(_rfx.environments())}) "
                f"and not a Gymnasium id ({e})"
            ) from e
    if not hasattr(env, "step") or not hasattr(env, "action_space"):
        raise TypeError(
            "env: expected a built-in name, a Gymnasium id or a Gymnasium environment, "
            f"got {type(env).__name__}"
        )
    return env


def _box_bounds(env):
    import gymnasium as gym

    obs, act = env.observation_space, env.action_space
    for what, space in (("observation", obs), ("action", act)):
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            raise TypeError(f"env: the {what} space must be a 1-D Box, got {space}")
    if not (np.all(np.isfinite(act.low)) and np.all(np.isfinite(act.high))):
        from rfx.errors import ConfigError

        raise ConfigError(f"env: the action space must be bounded, got {act}")
    as64 = lambda a: np.asarray(a, dtype=np.float64)  # noqa: E731
    return as64(obs.low), as64(obs.high), as64(act.low), as64(act.high)


# Stream of the default evaluation set's episode seeds and actions, apart from the run's.
_EVAL_STREAM = 0x65766C  # "evl"


def _default_eval_set(env, obs_low, obs_high, act_low, act_high, seed: int):
    """The evaluation set of a Gymnasium run given neither ``eval_inputs`` nor
    ``eval_targets``: ``(inputs, targets)`` of visited states when a separate instance of
    ``env`` can be made, else uniform points of the boxes without targets (with a warning)."""
    import warnings

    twin, why = _separate_instance(env)
    if twin is not None:
        try:
            inputs, targets = _visited_transitions(twin, seed, act_low, act_high,
                                                   _episode_steps(env) or 200)
        finally:
            twin.close()
        if len(inputs):
            return inputs, targets
        why = "its random-action episodes ended on their first step"
    uniform = _uniform_inputs(obs_low, obs_high, act_low, act_high, seed)
    if uniform is None:
        what = ("the observation box is unbounded, so no uniform points either: σ is not "
                "measured")
    else:
        what = (f"measuring σ on {EVAL_POINTS} uniform points of the observation and action "
                "boxes instead, which may be states the environment cannot be in (for "
                "Pendulum-v1 almost all are: cos² + sin² ≠ 1), and not the model's error")
    warnings.warn(
        f"rfx.explore: no visited-state evaluation set for this environment ({why}); {what}. "
        "Pass eval_inputs (and eval_targets, their true Δs) of states it visits.",
        stacklevel=3,
    )
    return uniform, None


def _separate_instance(env):
    """A new instance of ``env`` made from its spec, or ``(None, why not)``."""
    import gymnasium as gym

    spec = getattr(env, "spec", None)
    if spec is None:
        return None, "it has no spec to make a separate instance from"
    # The caller's render mode would open a window or collect frames for nothing.
    overrides = {"render_mode": None} if spec.kwargs.get("render_mode") is not None else {}
    try:
        twin = gym.make(spec, **overrides)
    except Exception as e:  # noqa: BLE001 - any failure to build means the fallback
        return None, f"gymnasium.make(env.spec) failed: {type(e).__name__}: {e}"
    if (twin.observation_space.shape != env.observation_space.shape
            or twin.action_space.shape != env.action_space.shape):
        twin.close()
        return None, "gymnasium.make(env.spec) made an environment with other spaces"
    return twin, ""


#: The behaviours of the default evaluation set, one per episode in turn.
EVAL_BEHAVIOURS = ("uniform", "bang-bang", "random-walk")
#: Bang-bang: the chance per step that an action dimension switches to its other bound.
_SWITCH = 0.1
#: Random walk: the std of a step, as a fraction of the action box's half-width.
_WALK = 0.2


def _behaviour_actions(kind: str, rng, low, high):
    """An endless stream of actions of one behaviour, from ``rng``."""
    mid, half = 0.5 * (low + high), 0.5 * (high - low)
    if kind == "uniform":
        while True:
            yield rng.uniform(low, high)
    elif kind == "bang-bang":
        side = rng.choice([-1.0, 1.0], size=low.size)
        while True:
            yield mid + half * side
            side = np.where(rng.random(low.size) < _SWITCH, -side, side)
    else:
        a = rng.uniform(low, high)
        while True:
            yield a
            a = np.clip(a + rng.normal(0.0, _WALK * half), low, high)


def _visited_transitions(env, seed: int, act_low, act_high, episode_steps: int):
    """``EVAL_POINTS`` transitions of a mix of behaviours on ``env`` (a separate instance), so
    that no explorer's kind of data is the yardstick: whole episodes, each reset with a seed
    drawn from ``seed``, of uniform random actions, bang-bang actions that switch each
    dimension with probability 0.1 per step, and random walks (Brownian, 1/f² noise: steps of
    0.2 × the half-width), in turn, until each behaviour has a third of the points; then a
    third drawn from each. Inputs are ``(obs, action)``, targets ``obs' − obs``. Transitions
    that terminate or truncate an episode are skipped (no reset counts as a step), as are
    non-finite ones; at most 40 000 steps are taken."""
    rng = np.random.default_rng([_EVAL_STREAM, seed])
    dtype = env.action_space.dtype
    share = -(-EVAL_POINTS // len(EVAL_BEHAVIOURS))
    pools: list[list[tuple[np.ndarray, np.ndarray]]] = [[] for _ in EVAL_BEHAVIOURS]
    # A bound on the steps: an environment that ends every episode at once yields nothing.
    budget = 20 * EVAL_POINTS
    episode = 0
    while budget > 0 and any(len(p) < share for p in pools):
        k = episode % len(EVAL_BEHAVIOURS)
        episode += 1
        actions = _behaviour_actions(EVAL_BEHAVIOURS[k], rng, act_low, act_high)
        obs, _ = env.reset(seed=int(rng.integers(2**31)))
        obs = np.asarray(obs, dtype=np.float64)
        for _ in range(episode_steps):
            if budget == 0:
                break
            budget -= 1
            action = next(actions).astype(dtype)
            next_obs, _, terminated, truncated, _ = env.step(action)
            next_obs = np.asarray(next_obs, dtype=np.float64)
            if terminated or truncated:
                break
            point = np.concatenate([obs, np.asarray(action, dtype=np.float64)])
            delta = next_obs - obs
            if np.all(np.isfinite(point)) and np.all(np.isfinite(delta)):
                pools[k].append((point, delta))
            obs = next_obs
    chosen = []
    for pool in pools:
        if len(pool) > share:
            keep = np.sort(rng.choice(len(pool), size=share, replace=False))
            pool = [pool[i] for i in keep]
        chosen.extend(pool)
    chosen = chosen[:EVAL_POINTS]
    d_obs = env.observation_space.shape[0]
    return (np.array([c[0] for c in chosen], dtype=np.float64).reshape(-1, d_obs + act_low.size),
            np.array([c[1] for c in chosen], dtype=np.float64).reshape(-1, d_obs))


def _uniform_inputs(obs_low, obs_high, act_low, act_high, seed: int):
    low = np.concatenate([obs_low, act_low])
    high = np.concatenate([obs_high, act_high])
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        return None
    rng = np.random.default_rng(seed)
    return rng.uniform(low, high, size=(EVAL_POINTS, low.size))


def _dt(env) -> float:
    base = env.unwrapped
    for attr in ("dt", "tau"):
        value = getattr(base, attr, None)
        if isinstance(value, (int, float)) and value > 0:
            return float(value)
    fps = env.metadata.get("render_fps")
    return 1.0 / fps if fps else 1.0


def _episode_steps(env) -> int | None:
    spec = getattr(env, "spec", None)
    steps = getattr(spec, "max_episode_steps", None)
    return int(steps) if isinstance(steps, int) and steps > 0 else None


def _gym_name(env) -> str:
    spec = getattr(env, "spec", None)
    return spec.id if spec is not None else type(env.unwrapped).__name__
