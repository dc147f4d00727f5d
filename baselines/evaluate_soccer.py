"""``dragons evaluate --env ssl_soccer_v0``: seeded episodes of the soccer env, line-ups side
by side.

Each ``--skill`` entry is one *line-up*: who plays every robot, as comma-separated
assignments ``WHO=PLAYER`` (a bare ``PLAYER`` means ``blue=PLAYER``). ``WHO`` is a team
(``blue``, ``yellow``) or a robot (``blue_0``; a robot's assignment overrides its team's).
Robots that no assignment names play ``scripted``. A ``PLAYER`` is

- ``scripted``: the scenario's scripted player (the env's default drivers,
  :mod:`envs.scenarios`: throw-in kicker, receivers and interceptors; open-play players);
- a named prior of :func:`envs.priors.known_priors` (``go_to_ball``, ``stand_still``,
  ``circle_pass``, ``traditional_throw_in``, ``dynamic_kick``): one instance per robot,
  reset at every episode start with the robot's target: in ``throw_in`` the kicker
  ``blue_0``'s is the intended receiver ``blue_1``'s position, every other robot's the
  centre of the goal it attacks;
- ``zero`` or ``random`` (a zero or uniform action for every robot of the team);
- a trained policy (an SB3 ``.zip`` checkpoint) run deterministically on every agent of the
  team, its observation and action shapes checked against the env's;
- a *policy folder* (:mod:`train.policy`: ``dragons train``'s ``best/``, a run folder, a
  copy under ``policies/``) of the throw-in's shared policy (``ssl_soccer_v0-throw_in``):
  its team (blue) plays the folder's line-up, each robot the player of the metadata's
  ``players`` (the kicker ``circle_pass``, the receivers ``scripted``) as its residual prior,
  with the folder's residual scale; the policy runs deterministically (its frozen
  normalisation) on the folder's ``learners``, a zero residual on the others. Its
  untrained (zero-residual) policy plays exactly the line-up ``blue_0=circle_pass``;
- an *export folder* of such a policy (``dragons export``): the same, with the exported
  network run by the host's runtime (:mod:`host.policy_runtime`, onnxruntime); it plays its
  source folder's episodes.

``zero``, ``random`` and policies play whole teams: those teams are the env's
``controlled`` teams (its agents); the robots of the other teams are the env's ``drivers``.
When no team plays by actions, blue is controlled with its players as the residual prior
and a zero residual, so the env executes exactly their commands. ``--env-kwargs`` holds the
env's keywords (``{"scenario": "open_play", "max_frames": 600}``; ``controlled`` and
``drivers`` come from the line-up). Examples::

    dragons evaluate --env ssl_soccer_v0 --skill scripted blue_0=circle_pass \\
        blue_0=traditional_throw_in --episodes 50
    dragons evaluate --env ssl_soccer_v0 --env-kwargs '{"scenario": "open_play"}' \\
        --skill blue=policy.zip,yellow=scripted blue=scripted,yellow=policy.zip
    dragons evaluate --env ssl_soccer_v0 --skill blue_0=circle_pass \\
        blue=policies/ssl_soccer_v0-throw_in --episodes 100

Every line-up runs the same ``--env-kwargs`` (a policy folder's training keywords are not
applied, so that the comparison stays paired).

Every line-up runs the same seeds (``reset(seed=seed + episode)``: the same start layouts),
so the comparison is paired. Per episode, at its end: ``outcome_<name>`` flags of the
scenario's outcomes (``success``, ``foul``, ``interception``, ``out_of_play``, ``goal``,
``max_frames``), ``success``, ``frame`` (its length), ``score_blue`` / ``score_yellow``,
``restarts`` (the referee's restarts during it), ``return_<team>`` (the mean episode return
of a controlled team's agents), and the throw-in's ``kicker_touched`` and
``pass_distance_m``; :func:`baselines.evaluate.summarise` makes the rates and means.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.cli import UsageError

TEAMS = ("blue", "yellow")
ACTION_PLAYERS = ("zero", "random")
OUTCOMES: dict[str, tuple[str, ...]] = {
    "throw_in": ("success", "foul", "interception", "out_of_play", "max_frames"),
    "open_play": ("goal", "max_frames"),
}
"""The outcomes a scenario's episodes end with (``info["outcome"]``)."""


def robot_names(env_kwargs: dict[str, Any]) -> list[str]:
    """The robots of the env that ``env_kwargs`` build (blue first, as the core)."""
    from envs.tasks.soccer_config import SCENARIOS, default_config

    scenario = env_kwargs.get("scenario", "throw_in")
    if scenario not in SCENARIOS:
        raise UsageError(f"--env-kwargs: scenario must be one of {SCENARIOS}, got {scenario!r}")
    base = default_config(scenario)
    counts = {"blue": env_kwargs.get("n_blue", base.n_blue)}
    counts["yellow"] = env_kwargs.get("n_yellow", base.n_yellow)
    for team, n in counts.items():
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise UsageError(f"--env-kwargs: n_{team} must be a whole number >= 0, got {n!r}")
    return [f"{team}_{i}" for team in TEAMS for i in range(counts[team])]


def parse_lineup(spec: str, names: Sequence[str], priors: Sequence[str]) -> dict[str, str]:
    """Robot name -> player of a line-up ``spec`` (module docstring).

    Raises:
        UsageError: an unknown team, robot or player, a robot given twice, or an action
            player (``zero``, ``random``, a policy) for one robot of a team.
    """
    from baselines.evaluate import is_policy_path

    team_of = {name: name.rsplit("_", 1)[0] for name in names}
    out = dict.fromkeys(names, "scripted")
    teams: dict[str, str] = {}
    robots: dict[str, str] = {}
    for part in spec.split(","):
        who, sep, player = part.strip().rpartition("=")
        who = who.strip() if sep else "blue"
        player = player.strip()
        if player not in ("scripted", *ACTION_PLAYERS, *priors) and not is_policy_path(player):
            raise UsageError(
                f"--skill {spec!r}: unknown player {player!r}: not one of "
                f"{sorted(['scripted', *ACTION_PLAYERS, *priors])} and not a file"
            )
        if who not in (*TEAMS, *names):
            raise UsageError(
                f"--skill {spec!r}: {who!r} is no team or robot (teams {list(TEAMS)}, "
                f"robots {list(names)})"
            )
        target = teams if who in TEAMS else robots
        if who in target:
            raise UsageError(f"--skill {spec!r}: {who} is given twice")
        if who not in TEAMS and _plays_by_actions(player):
            raise UsageError(
                f"--skill {spec!r}: {who}={player}: zero, random and policies play a whole "
                f"team ({team_of[who]}={player}); a robot takes a skill or scripted"
            )
        target[who] = player
    for name in names:
        out[name] = robots.get(name, teams.get(team_of[name], "scripted"))
        if _plays_by_actions(teams.get(team_of[name], "")) and name in robots:
            raise UsageError(
                f"--skill {spec!r}: {name} cannot play {robots[name]} while its team plays "
                f"{teams[team_of[name]]} (its agents)"
            )
    return out


def _plays_by_actions(player: str) -> bool:
    from baselines.evaluate import is_policy_path

    return player in ACTION_PLAYERS or (player not in ("", "scripted") and is_policy_path(player))


def is_policy_dir(player: str) -> bool:
    """Whether a player names a policy folder (:func:`train.policy.resolve_policy_dir`) or
    an export folder of one (:func:`host.policy_runtime.is_export_dir`)."""
    from host.policy_runtime import is_export_dir
    from train.checkpoint import CheckpointError
    from train.policy import resolve_policy_dir

    if not Path(player).is_dir():
        return False
    if is_export_dir(player):
        return True
    from train.rllib_trainer import is_rllib_policy_dir

    if is_rllib_policy_dir(player):  # dragons train --engine rllib
        return True
    try:
        resolve_policy_dir(player)
    except CheckpointError:
        return False
    return True


def _load_folder(player: str, team: str, agents: list[str], scenario: str):
    """The :class:`train.policy.PolicyDir` of a team's policy folder (or the
    :class:`host.policy_runtime.ExportedPolicy` of an export folder, run by onnxruntime,
    or the :class:`train.rllib_policy.RLlibPolicy` of an RLlib policy folder), checked to
    fit.

    Raises:
        UsageError: not a throw-in shared policy, another scenario, learners or robots the
            team does not have, another team than blue.
    """
    from host.policy_runtime import PolicyMismatch, is_export_dir, load_exported
    from train.checkpoint import CheckpointError
    from train.policy import load_policy_dir
    from train.rllib_trainer import is_rllib_policy_dir

    try:
        if is_export_dir(player):
            policy = load_exported(player)
        elif is_rllib_policy_dir(player):  # an RLlib policy folder: its RLModule
            from train.rllib_policy import load_rllib_policy

            policy = load_rllib_policy(player)
        else:
            policy = load_policy_dir(player)
    except (CheckpointError, PolicyMismatch) as exc:
        raise UsageError(f"--skill: {exc}") from exc
    meta = policy.metadata
    where = f"--skill {team}={player}"
    players, learners = meta.get("players"), meta.get("learners")
    if players is None or learners is None:
        raise UsageError(
            f"{where}: {str(policy.path)!r} ({meta['env_id']}) records no learners and "
            "players: not a shared policy of ssl_soccer_v0-throw_in (a .zip plays without "
            "priors)"
        )
    if team != "blue" or meta.get("scenario", scenario) != scenario:
        raise UsageError(
            f"{where}: the policy plays blue in {meta.get('scenario')!r}, not {team} in "
            f"{scenario!r}"
        )
    missing = [a for a in [*learners, *players] if a not in agents]
    if missing:
        raise UsageError(f"{where}: the policy's robots {missing} are not agents {agents}")
    return policy


def _folder_actor(policy: Any, agents: list[str], env: Any) -> Callable:
    """``act(obs (m, n), rng)``: the folder's policy on its learners, zero on the others."""
    from train.checkpoint import CheckpointError

    size = int(env.observation_space(agents[0]).shape[0])
    if size != policy.metadata["observation_size"]:
        raise CheckpointError(
            f"--skill: policy {str(policy.path)!r} takes observations of size "
            f"{policy.metadata['observation_size']}, ssl_soccer_v0 gives {size}"
        )
    cols = [agents.index(a) for a in policy.metadata["learners"]]
    out = np.zeros((len(agents), 6), np.float32)

    def act(obs, rng):
        out[cols] = policy.predict(obs[cols])
        return out

    return act


class _Skill:
    """A named prior driving one robot, reset with the robot's target at its first call of
    an episode (:meth:`new_episode` arms it), from the world it is given."""

    def __init__(self, prior: Callable) -> None:
        self.prior, self.pending = prior, True
        self.target: Callable[[Any], np.ndarray | None] = lambda world: None

    def new_episode(self) -> None:
        self.pending = True

    def __call__(self, world: Any, row: int):
        if self.pending:
            from envs.priors import reset_prior

            reset_prior(self.prior, self.target(world))
            self.pending = False
        return self.prior(world, row)

    def sent(self, command: Any) -> None:
        """The prior's ``sent`` hook, where it has one (:mod:`envs.priors`)."""
        hook = getattr(self.prior, "sent", None)
        if hook is not None:
            hook(command)


class _Dispatch:
    """One prior over several robots: each row's own driver (the all-driven line-up, a
    policy folder's players)."""

    def __init__(self) -> None:
        self.by_row: dict[int, Callable] = {}

    def prior_of(self, row: int) -> Callable | None:
        """The player of ``row`` (the soccer task looks its ``sent`` hook up here)."""
        return self.by_row.get(row)

    def __call__(self, world: Any, row: int):
        return self.by_row[row](world, row)


def _target(scenario: str, names: Sequence[str], name: str, half_length: float):
    """The robot's skill target from the tracker's world (module docstring)."""
    if scenario == "throw_in" and name == "blue_0":
        receiver = names.index("blue_1")
        return lambda world: np.array(world.robots[receiver, :2], dtype=np.float64)
    goal = np.array([half_length if name.startswith("blue") else -half_length, 0.0])
    return lambda world: goal


def _actor(player: str, agents: list[str], env: Any) -> Callable:
    """``act(obs (m, n), rng) -> (m, 6)`` actions of a team's agents."""
    from baselines.evaluate import load_checked

    shape = (len(agents), *env.action_space(agents[0]).shape)
    if player == "zero":
        zeros = np.zeros(shape, np.float32)
        return lambda obs, rng: zeros
    if player == "random":
        return lambda obs, rng: rng.uniform(-1.0, 1.0, shape).astype(np.float32)
    agent = agents[0]  # a team's agents share their spaces (one observation layout)
    model = load_checked(
        Path(player),
        env.observation_space(agent),
        env.action_space(agent),
        f"ssl_soccer_v0 agent {agent}",
    )
    return lambda obs, rng: model.predict(obs, deterministic=True)[0]


def build(spec: str, env_kwargs: dict[str, Any]) -> tuple[Any, list, list[_Skill]]:
    """The env of a line-up, its ``(team, agents, act)`` per controlled team and its skills.

    Raises:
        UsageError: a bad line-up, a keyword the line-up sets, or one the env refuses.
    """
    from baselines.evaluate import make_env
    from envs.priors import known_priors
    from envs.ssl_soccer_v0 import parallel_env

    for key in ("controlled", "drivers"):
        if key in env_kwargs:
            raise UsageError(f"--env-kwargs: {key!r} comes from the --skill line-up, not here")
    names = robot_names(env_kwargs)
    factories = known_priors()
    players = parse_lineup(spec, names, list(factories))
    team_of = {n: n.rsplit("_", 1)[0] for n in names}
    scenario = env_kwargs.get("scenario", "throw_in")
    folders = {
        t: players[n] for n in names if is_policy_dir(players[n]) for t in [team_of[n]]
    }  # team -> policy folder (a whole team plays it: parse_lineup)
    policy = None
    if folders:
        team, folder = next(iter(folders.items()))
        others = [
            t
            for t in TEAMS
            if t != team and any(_plays_by_actions(players[n]) for n in names if team_of[n] == t)
        ]
        if len(folders) > 1 or others or "prior" in env_kwargs or "residual_scale" in env_kwargs:
            raise UsageError(
                f"--skill {spec!r}: a policy folder plays its team with its own priors and "
                "residual scale; the other team plays scripted or skills, and --env-kwargs "
                "sets no prior or residual_scale"
            )
        team_agents = [n for n in names if team_of[n] == team]
        policy = _load_folder(folder, team, team_agents, scenario)
        for agent, player in policy.metadata["players"].items():
            players[agent] = player  # the folder's line-up: its residual priors
    skills = {n: _Skill(factories[p]()) for n, p in players.items() if p in factories}
    controlled = [
        t
        for t in TEAMS
        if t in folders or any(_plays_by_actions(players[n]) for n in names if team_of[n] == t)
    ]
    dispatch = None
    if policy is not None:  # the folder's players are its team's residual prior
        dispatch = _Dispatch()
    elif not controlled:  # every robot driven: blue's drivers become its residual prior
        if "prior" in env_kwargs:
            raise UsageError(
                "--env-kwargs: 'prior' needs a team played by zero, random or a policy"
            )
        controlled, dispatch = ["blue"], _Dispatch()
    drivers = {n: d for n, d in skills.items() if team_of[n] not in controlled}
    extra: dict[str, Any] = {"controlled": tuple(controlled), "drivers": drivers}
    if dispatch is not None:
        extra["prior"] = dispatch
    if policy is not None:
        extra["residual_scale"] = policy.residual_scale
    env = make_env(parallel_env, env_kwargs, **extra)
    if dispatch is not None:
        rows = [r for r, n in enumerate(names) if team_of[n] == controlled[0]]
        scripted = env.task.default_drivers(rows)  # the scenario's players
        dispatch.by_row = {r: skills.get(names[r], scripted[r]) for r in rows}
    for name, skill in skills.items():
        skill.target = _target(env.scenario, names, name, env.field.half_length_m)
    actors = []
    for t, team in enumerate(TEAMS):
        agents = [a for a in env.possible_agents if team_of[a] == team]
        if team in controlled:
            if policy is not None:
                actors.append((t, agents, _folder_actor(policy, agents, env)))
                continue
            player = "zero" if dispatch is not None else players[agents[0]]
            actors.append((t, agents, _actor(player, agents, env)))
    return env, actors, list(skills.values())


def run_episode(env: Any, actors: list, skills: list[_Skill], seed: int) -> dict[str, Any]:
    """One episode from ``reset(seed=seed)``; its end-of-episode record (module docstring)."""
    for skill in skills:
        skill.new_episode()
    rngs = {t: np.random.default_rng([seed, t]) for t, _, _ in actors}
    obs, infos = env.reset(seed=seed)
    returns = dict.fromkeys(env.possible_agents, 0.0)
    restarts = 0
    first = env.possible_agents[0]
    while env.agents:
        actions = {}
        for t, agents, act in actors:
            acts = act(np.stack([obs[a] for a in agents]), rngs[t])
            actions.update(zip(agents, acts, strict=True))
        obs, rewards, _, _, infos = env.step(actions)
        for agent, r in rewards.items():
            returns[agent] += r
        restarts += infos[first]["restart"] != ""
    info = infos[first]
    record = {k: v for k, v in info.items() if not k.startswith("reward_") and k != "goal"}
    for outcome in OUTCOMES[env.scenario]:
        record[f"outcome_{outcome}"] = info["outcome"] == outcome
    record["restarts"] = restarts
    for t, agents, _ in actors:
        record[f"return_{TEAMS[t]}"] = float(np.mean([returns[a] for a in agents]))
    return record


def evaluate_soccer(
    lineups: Sequence[str],
    episodes: int,
    seed: int,
    env_kwargs: dict[str, Any],
    progress: bool = True,
) -> dict[str, dict[str, Any]]:
    """``episodes`` seeded episodes of ``ssl_soccer_v0`` for every line-up.

    Returns:
        ``{lineup: {"episodes", "success_rate", "<metric>": {"mean", "std", "n"},
        "per_episode": [record, ...]}}`` (:func:`baselines.evaluate.summarise`).
    """
    from tqdm import tqdm

    from baselines.evaluate import summarise

    results: dict[str, dict[str, Any]] = {}
    for spec in lineups:
        env, actors, skills = build(spec, env_kwargs)
        bar = tqdm(range(episodes), desc=spec, disable=not progress, leave=False)
        finals = [run_episode(env, actors, skills, seed + ep) for ep in bar]
        env.close()
        results[spec] = summarise(finals)
    return results
