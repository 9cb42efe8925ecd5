"""The three run-level jobs behind ``vgsd pretrain | train | eval`` (and the trainer node)."""

from __future__ import annotations

import contextlib
import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from vgsd_ros.data.atomic import atomic_write_text
from vgsd_ros.data.bag_reader import PriorData, frame_codec, observation_kind, read_prior
from vgsd_ros.data.episodes_bag import write_state_episodes
from vgsd_ros.data.pairs import EpisodeIndex
from vgsd_ros.data.replay import EpisodeReplay
from vgsd_ros.envs import make_env
from vgsd_ros.learning.actor_process import ACTOR_PROCESSES
from vgsd_ros.learning.checkpoint import load_checkpoint, repair_run_dir, run_settings, save_checkpoint
from vgsd_ros.learning.config import CHECKPOINT_EVERY, EVAL_EPISODES_PER_SKILL, VGSDConfig
from vgsd_ros.learning.joint_reading import JOINT_READING_FILE
from vgsd_ros.learning.pretrain import pretrain
from vgsd_ros.learning.prior_demos import give_prior_demos
from vgsd_ros.learning.train import REPLAY_SIZE, train_skills
from vgsd_ros.ray_cluster import check_cluster

if TYPE_CHECKING:
    from vgsd_ros.learning.agent import VGSDAgent

REPLAY_FILE = "replay.npz"  # a run's phase-2 replay, saved at each checkpoint for `vgsd train` to continue


class RunLog:
    """TensorBoard scalars under ``RUN/tb`` plus a JSON-lines copy in ``RUN/log.jsonl``."""

    def __init__(self, run_dir: Path) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self._tb = SummaryWriter(str(run_dir / "tb"))
        self._jsonl = open(run_dir / "log.jsonl", "a", buffering=1)  # line-buffered: readable while a run goes on

    def __call__(self, phase: str, metrics: dict[str, float], step: int) -> None:
        for k, v in metrics.items():
            self._tb.add_scalar(f"{phase}/{k}", v, step)
        self._jsonl.write(json.dumps({"phase": phase, "step": step, **metrics}) + "\n")

    def close(self) -> None:
        self._tb.close()
        self._jsonl.close()


def _bar(total: int, desc: str, quiet: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="step", disable=quiet, dynamic_ncols=True, mininterval=1.0)


def load_prior_for(cfg: VGSDConfig, priors: Sequence[str | Path], quiet: bool = True) -> PriorData:
    """The prior as the run's models read it: joint states as recorded; video (an image
    ``observation_topic``) as the frozen encoder's features, each bag encoded once and cached."""
    paths = [Path(p) for p in priors]
    if not paths:
        raise ValueError("prior: expected at least one bag path")
    if observation_kind(paths[0], cfg.observation_topic) == "state":
        return read_prior(paths, topic=cfg.observation_topic, joint_names=cfg.joint_names or None)
    from tqdm import tqdm

    from vgsd_ros.data.feature_cache import encoded_prior
    from vgsd_ros.learning.encoders import encoder_for

    encoder = encoder_for(cfg)

    def encode(frames):
        with tqdm(
            total=len(frames), desc=f"encode ({encoder.name})", unit="frame", disable=quiet, dynamic_ncols=True
        ) as bar:
            return encoder(frames, progress=bar.update)

    return encoded_prior(
        paths,
        lambda bag: read_prior(bag, topic=cfg.observation_topic),
        encode,
        encoder.identity,
        reading=f"topic={cfg.observation_topic}",
        log=None if quiet else print,
    )


def prior_through_other_cameras(cfg: VGSDConfig, priors: Sequence[str | Path], quiet: bool = True) -> list[PriorData]:
    """``augment_views`` copies of a video prior's features, each episode of each copy through a
    random camera look (``random_looks``: ``augment_shift``, ``augment_colour``,
    ``augment_exposure``), drawn from ``seed``; each copy encoded once and cached as a prior is."""
    from tqdm import tqdm

    from vgsd_ros.data.camera_look import random_looks
    from vgsd_ros.data.feature_cache import bag_digest, encoded_prior
    from vgsd_ros.learning.encoders import encoder_for

    encoder = encoder_for(cfg)
    # each bag's looks drawn from its contents: hashed once, not once per view
    digest = {Path(p): int(bag_digest(p)[:8], 16) for p in priors}
    copies = []
    for view in tqdm(range(cfg.augment_views), desc="other cameras", unit="view", disable=quiet, dynamic_ncols=True):
        looks_of = f"looks={cfg.seed},{view},{cfg.augment_shift},{cfg.augment_colour},{cfg.augment_exposure}"

        def read(bag: Path, view: int = view):
            video = read_prior(bag, topic=cfg.observation_topic)
            rng = np.random.default_rng([cfg.seed, view, digest[bag]])
            looks = random_looks(
                rng, len(video), shift=cfg.augment_shift, colour=cfg.augment_colour, exposure=cfg.augment_exposure
            )
            return video.mapped_each(looks)

        reading = f"topic={cfg.observation_topic}|{looks_of}"
        copies.append(encoded_prior(list(digest), read, encoder, encoder.identity, reading=reading))
    return copies


def observed_prior(cfg: VGSDConfig, run: str | Path, priors: Sequence[str | Path], quiet: bool = True) -> PriorData:
    """The prior as a trained run's models read it: video through the run's encoder and its
    saved projection (``features.pt``), which must belong to that encoder."""
    data = load_prior_for(cfg, priors, quiet)
    if data.kind != "features":
        return data
    from vgsd_ros.learning.frame_features import FrameObserver

    return data.mapped(FrameObserver.for_run(run, cfg).projection)


def run_env(cfg: VGSDConfig, run: str | Path, meta: dict[str, Any], **env_options):
    """The env a run's policy acts in (``env_options`` to its constructor); for a video run,
    seen through the camera as the prior was (its frame size) and through the run's encoder
    (``CameraEnv``)."""
    env = make_env(cfg.env, **env_options)
    if meta.get("observation") != "features":
        return env
    from vgsd_ros.learning.camera_env import CameraEnv
    from vgsd_ros.learning.frame_features import FrameObserver

    height, width = meta["frame_size"]  # written by pretrain_run for every video run
    return CameraEnv(env, FrameObserver.for_run(run, cfg), width=width, height=height)


def pretrain_run(
    cfg: VGSDConfig, priors: Sequence[str | Path], out: str | Path, quiet: bool = False, force: bool = False
) -> Path:
    """Phase 1 from bags into a new run directory (an existing run only with ``force``)."""
    from vgsd_ros.learning.checkpoint import MODEL_FILE

    out = Path(out)
    if (out / MODEL_FILE).exists() and not force:
        raise FileExistsError(
            f"--out {out}: a run is there already (its {MODEL_FILE} would be replaced); "
            "pass --force to pretrain over it, or choose another directory"
        )
    prior = load_prior_for(cfg, priors, quiet)
    for note in prior.notes:  # read, but unlike a prior of behaviours: said, not refused
        print(f"note: {note}", file=sys.stderr)
    if cfg.augment_views and prior.kind != "features":
        raise ValueError(f"augment_views: a prior of {prior.kind} observations has no camera to vary; set it to 0")
    out.mkdir(parents=True, exist_ok=True)  # after the prior is read: a bad bag leaves no empty run behind
    env = make_env(cfg.env)
    views: list[list[np.ndarray]] = []
    if prior.kind == "features":
        from vgsd_ros.learning.encoders import encoder_for
        from vgsd_ros.learning.frame_features import FeatureProjection

        # the robot's camera frames are coded alike (frame_features.py)
        codec = frame_codec(priors[0], cfg.observation_topic)
        projection = FeatureProjection.fit(
            np.concatenate(prior.episodes), cfg.feature_dim, encoder_for(cfg).identity, codec
        )
        projection.save(out)
        prior = prior.mapped(projection)
        # projected onto the recording's own components: what the other cameras change is
        # measured in the directions the recording varies in
        views = [other.mapped(projection).episodes for other in prior_through_other_cameras(cfg, priors, quiet)]
    if prior.kind == "state" and (
        cfg.joint_names and tuple(cfg.joint_names) != env.joint_names or prior.joint_names != env.joint_names
    ):
        raise ValueError(
            f"prior: joints {list(prior.joint_names)} do not match env {cfg.env} joints {list(env.joint_names)}"
        )
    cfg = cfg.updated({"joint_names": list(env.joint_names)})
    # a video run's policy also reads the robot's own joints, after what the camera shows
    obs_dim = prior.episodes[0].shape[1] + len(env.joint_names) if prior.kind == "features" else None
    log = RunLog(out)
    t0 = time.perf_counter()
    with _bar(2 * cfg.pretrain_steps, "pretrain", quiet) as bar:
        agent = pretrain(
            cfg, prior.episodes, env.action_spec.dim, log=log, progress=bar.update, obs_dim=obs_dim, views=views
        )
    log.close()
    meta = {
        "env": cfg.env,
        "phase": "pretrain",
        "env_steps": 0,
        "prior": [str(p) for p in priors],  # as given, so a run in the repo stays portable
        "joint_names": list(env.joint_names),
        "pretrain_seconds": round(time.perf_counter() - t0, 1),
        "prior_episodes": len(prior),
        "observation": prior.kind,
    }
    if prior.kind == "features":
        meta |= {
            "encoder": projection.encoder,
            "feature_dim": projection.dim,
            "frame_size": list(prior.frame_size),
            "frame_codec": projection.frame_codec,
        }
    save_checkpoint(out, agent, meta)
    return out


def prior_paths(meta: dict[str, Any], override: Sequence[str | Path] | None) -> list[Path]:
    paths = [Path(p) for p in (override or meta.get("prior", []))]
    if not paths:
        raise ValueError("prior: the run names no prior bag; pass --prior")
    return paths


def agent_like(cfg: VGSDConfig, obs_dim: int, action_dim: int, reward_dim: int) -> "VGSDAgent":
    """A fresh VGSD agent of these shapes (an actor process builds its copy of the learner so)."""
    from vgsd_ros.learning.agent import VGSDAgent

    return VGSDAgent(cfg, obs_dim, action_dim, reward_dim)


ACTOR_MODES = ("auto", "process", "inline")


def uses_actor_process(mode: str, meta: dict[str, Any]) -> bool:
    """Whether phase 2 acts in processes of its own: ``process``, ``inline``, or ``auto`` — for a
    video run, whose step renders and encodes a frame (tens of milliseconds the learner can
    spend updating on the other core), not for a state run, whose step takes microseconds."""
    return mode == "process" or (mode == "auto" and meta.get("observation") == "features")


@dataclass
class Phase2:
    """A run ready for phase 2: its agent (with the prior's demonstrations), meta data, prior,
    env, the replay it saved and the env step it continues from."""

    run: Path
    agent: "VGSDAgent"
    meta: dict[str, Any]
    prior: EpisodeIndex
    env: Any
    replay: EpisodeReplay | None
    start: int
    steps: int  # how many steps this phase 2 takes
    env_options: dict[str, Any]

    def actor_makers(self) -> tuple[Callable[[], Any], Callable[[], Any]]:
        """What builds, wherever an actor acts, an env as ``env`` is built and a learner of this agent's shape."""
        a, cfg = self.agent, self.agent.cfg
        return (
            partial(run_env, cfg, self.run, self.meta, **self.env_options),
            partial(agent_like, cfg, a.obs_dim, a.action_dim, a.reward_dim),
        )

    def actor_pool(self, processes: int = ACTOR_PROCESSES):
        """An ``ActorPool`` acting as this run's agent, each process in an env of its own built as ``env`` is."""
        from vgsd_ros.learning.actor_process import ActorPool

        return ActorPool(*self.actor_makers(), processes=processes)

    def ray_workers(self, workers: int, cluster: str = "ray"):
        """A ``RayActorPool``: ``workers`` simulator workers as Ray actors, each acting as this run's agent."""
        from vgsd_ros.learning.ray_workers import RayActorPool

        return RayActorPool(*self.actor_makers(), workers=workers, cluster=cluster)


def phase2_of(
    run: str | Path,
    steps: int | None = None,
    prior: Sequence[str | Path] | None = None,
    overrides: dict[str, Any] | None = None,
    **env_options,
) -> Phase2:
    """Load ``run`` for ``steps`` (default ``train_steps``) more phase-2 steps: settings from its
    ``config.yaml``, then ``overrides``; ``env_options`` go to the env's constructor."""
    run = Path(run)
    if steps is not None and steps < 1:  # before anything is read: a negative count would be recorded
        raise ValueError(f"--steps: expected at least 1 more env step, got {steps}")
    # settings missing from an older run's config.yaml keep the checkpoint's values
    agent, meta = load_checkpoint(run, run_settings(run) | (overrides or {}))
    for repaired in repair_run_dir(run, meta):  # a run killed while saving goes on from its model
        print(f"{run}: {repaired}")
    steps = agent.cfg.train_steps if steps is None else steps
    paths = prior_paths(meta, prior)
    data = observed_prior(agent.cfg, run, paths)
    env = run_env(agent.cfg, run, meta, **env_options)
    start = int(meta.get("env_steps", 0))
    replay = _saved_replay(run, agent, env, start, steps)
    give_prior_demos(agent, data, paths, env, saved_reading=run / JOINT_READING_FILE if start else None)
    return Phase2(run, agent, meta, EpisodeIndex(data.episodes), env, replay, start, steps, env_options)


def train_run(
    run: str | Path,
    steps: int | None = None,
    prior: Sequence[str | Path] | None = None,
    quiet: bool = False,
    overrides: dict[str, Any] | None = None,
    actor: str = "auto",
    actor_processes: int | None = None,
    checkpoint_every: int = CHECKPOINT_EVERY,
    workers: int = 0,
    cluster: str = "ray",
) -> Path:
    """Phase 2; continues from the run's checkpoint and saves over it. With ``actor`` (see
    ``uses_actor_process``) the robot acts in ``actor_processes`` processes of its own while this
    one learns (learning/actor_process.py; ``ACTOR_PROCESSES`` where None); with ``workers``, in
    that many simulator workers on Ray (``cluster``: a local Ray or ``ray://HOST:PORT``;
    learning/ray_workers.py) instead.

    Hyperparameters come from the run's ``config.yaml`` and then ``overrides``, so phase 2
    settings can be changed between ``vgsd pretrain`` and ``vgsd train``.
    """
    if actor not in ACTOR_MODES:  # before anything is read or written
        raise ValueError(f"actor: expected one of {', '.join(ACTOR_MODES)}, got {actor!r}")
    if workers < 0:
        raise ValueError(f"--workers: expected 0 (none) or more simulator workers, got {workers}")
    if workers:
        check_cluster(cluster)
    run = Path(run)
    p = phase2_of(run, steps, prior, overrides)
    agent, meta, steps = p.agent, p.meta, p.steps
    log = RunLog(run)
    t0 = time.perf_counter()
    seconds = float(meta.get("train_seconds", 0.0))

    def checkpoint(replay: EpisodeReplay, step: int) -> None:
        meta.update(phase="train", env_steps=step, train_seconds=round(seconds + time.perf_counter() - t0, 1))
        save_checkpoint(run, agent, meta)  # the model first: a replay newer than its model is never read
        replay.save(run / REPLAY_FILE)
        if getattr(agent, "joint_reading", None) is not None:  # a baseline reads no joints
            agent.joint_reading.save(run / JOINT_READING_FILE)

    with contextlib.ExitStack() as stack:
        if workers:
            acting = stack.enter_context(p.ray_workers(workers, cluster))
        elif uses_actor_process(actor, meta):
            acting = stack.enter_context(p.actor_pool(actor_processes or ACTOR_PROCESSES))
        else:
            acting = None
        bar = stack.enter_context(_bar(steps, "train", quiet))
        replay = train_skills(
            agent,
            p.env,
            p.prior,
            steps,
            log=log,
            progress=bar.update,
            start_step=p.start,
            replay=p.replay,
            checkpoint=checkpoint,
            checkpoint_every=checkpoint_every,
            actor=acting,
        )
    log.close()
    checkpoint(replay, p.start + steps)
    return run


def _saved_replay(run: Path, agent, env, start: int, steps: int) -> EpisodeReplay | None:
    """The replay a stopped run saved at its last checkpoint, with room for ``steps`` more; None
    for a run that has not trained yet or whose replay does not fit its model."""
    path = run / REPLAY_FILE
    if start == 0 or not path.is_file():
        return None
    saved = EpisodeReplay.load(path, room_steps=steps + env.episode_length, max_steps=REPLAY_SIZE)
    if saved.obs.shape[2] != agent.obs_dim or saved.T != env.episode_length:
        print(
            f"{path}: episodes of {saved.T} steps of {saved.obs.shape[2]} values do not fit this run; starting "
            "a new replay"
        )
        return None
    return saved


def eval_run(
    run: str | Path,
    out: str | Path,
    episodes_per_skill: int | None = None,
    prior: Sequence[str | Path] | None = None,
    quiet: bool = False,
    overrides: dict[str, Any] | None = None,
) -> dict:
    """Rollouts per skill to ``OUT/rollouts`` (a bag), ``OUT/metrics.json``, ``OUT/trajectories.png``;
    ``overrides`` change the saved settings for these rollouts only."""
    from vgsd_ros.evaluation.metrics import evaluate_skills, mode_mean_paths
    from vgsd_ros.evaluation.plots import plot_trajectories
    from vgsd_ros.evaluation.rollouts import rollout_skills

    agent, meta = load_checkpoint(run, overrides)
    n = EVAL_EPISODES_PER_SKILL if episodes_per_skill is None else episodes_per_skill
    if n < 1:
        raise ValueError(f"--episodes-per-skill: expected at least 1, got {n}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    bag = _claim_eval_out(out)
    if meta.get("observation") == "features":
        return _eval_video_run(run, agent, meta, n, out, bag)
    data = load_prior_for(agent.cfg, prior_paths(meta, prior))
    EpisodeIndex(data.episodes)  # the modes are read off these: values a model cannot hold are refused
    env = make_env(agent.cfg.env)
    paths, rewards = rollout_skills(agent, env, n)
    metrics = evaluate_skills(paths, mode_mean_paths(data.episodes, data.labels), rewards)
    metrics["run"] = str(run)
    metrics["env_steps"] = meta.get("env_steps", 0)
    episodes = [p for z in sorted(paths) for p in paths[z]]
    labels = [f"skill:{z}" for z in sorted(paths) for _ in paths[z]]
    write_state_episodes(bag, episodes, labels, env.joint_names, env.control_period)
    atomic_write_text(out / "metrics.json", json.dumps(metrics, indent=2))
    skill_modes = {s["skill"]: s["mode"] for s in metrics["skills"]}
    plot_trajectories(
        out / "trajectories.png",
        data.episodes,
        paths,
        skill_modes,
        title=f"{Path(run).name}: coverage {metrics['coverage']:.2f}",
    )
    return metrics


#: what ``vgsd eval`` writes into its ``--out``, and the file that says it wrote them
EVAL_OUTPUTS = ("metrics.json", "trajectories.png", "contact_sheet.png", "rollouts")
EVAL_MANIFEST = ".vgsd_eval.json"


def _claim_eval_out(out: Path) -> Path:
    """Make ``OUT`` ready for an eval and return ``OUT/rollouts``: what an earlier eval wrote
    there (its manifest lists it) is replaced, anything else of the same name is an error, and
    nothing of the user's is touched."""
    import shutil

    manifest = out / EVAL_MANIFEST
    ours = set(json.loads(manifest.read_text())["files"]) if manifest.is_file() else set()
    theirs = [name for name in EVAL_OUTPUTS if (out / name).exists() and name not in ours]
    if theirs:
        raise FileExistsError(
            f"--out {out}: {', '.join(theirs)} there were not written by 'vgsd eval' (no {EVAL_MANIFEST} lists "
            "them), and would be replaced; choose another directory"
        )
    for name in ours & set(EVAL_OUTPUTS):
        path = out / name
        if path.is_dir():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()
    atomic_write_text(manifest, json.dumps({"files": list(EVAL_OUTPUTS)}))  # before writing any of them
    return out / "rollouts"


def _eval_video_run(run: Path, agent, meta: dict[str, Any], n: int, out: Path, bag: Path) -> dict:
    """A kitchen run from pixels: each skill's success rate at each task, the rollouts as a bag
    (camera, joints and objects each step), a contact sheet with a row per skill."""
    from vgsd_ros.envs.kitchen import tasks_achieved
    from vgsd_ros.evaluation.kitchen_eval import kitchen_metrics, rollout_kitchen_skills, write_rollouts_bag
    from vgsd_ros.evaluation.plots import contact_sheet

    env = run_env(agent.cfg, run, meta)
    rollouts = rollout_kitchen_skills(agent, env, n)
    metrics = kitchen_metrics(rollouts) | {"run": str(run), "env_steps": meta.get("env_steps", 0)}
    write_rollouts_bag(bag, rollouts, env)
    atomic_write_text(out / "metrics.json", json.dumps(metrics, indent=2))
    first = {}
    for r in rollouts:
        first.setdefault(r.skill, r)
    labels = [f"skill {z}: {', '.join(tasks_achieved(np.stack(r.objects))) or '-'}" for z, r in first.items()]
    contact_sheet(out / "contact_sheet.png", [np.stack(r.frames) for r in first.values()], labels)
    env.close()
    return metrics


def finetune_run(
    run: str | Path,
    task: str,
    steps: int = 10000,
    out: str | Path | None = None,
    quiet: bool = False,
    settings: dict[str, Any] | None = None,
) -> dict:
    """Phase 3: finetune a trained run's best skill for ``task`` into ``out`` (default RUN/finetune),
    a run directory of its own (the pretrained run is left as it was); the learning curve goes to
    ``out/finetune.json`` and ``out/finetune.png``. ``settings``: the config's phase-3 fields
    (``finetune_*``) to finetune with instead of the run's."""
    from vgsd_ros.evaluation.plots import plot_finetune
    from vgsd_ros.learning.finetune import SUCCESS_RATE, ObjectTask, finetune, parse_task

    reach = parse_task(task)
    settings = dict(settings or {})
    if other := sorted(k for k in settings if not k.startswith("finetune_") and k != "seed_frames"):
        raise ValueError(
            f"finetune settings: {other} are not phase 3's; expected finetune_* fields of the config, or seed_frames"
        )
    run = Path(run)
    agent, meta = load_checkpoint(run, run_settings(run))
    agent.cfg = agent.cfg.updated(settings)  # the config's own checks name a bad value
    env = run_env(agent.cfg, run, meta)
    if isinstance(reach, ObjectTask):
        if reach.state_dim != len(env.object_joint_names):
            raise ValueError(f"task {task!r}: a kitchen task, and run {run} is in {agent.cfg.env}")
    elif len(reach.target) > agent.obs_dim:
        raise ValueError(
            f"task {task!r}: {len(reach.target)} target values for {agent.obs_dim}-dimensional observations"
        )
    out = Path(out) if out is not None else run / "finetune"
    out.mkdir(parents=True, exist_ok=True)
    log = RunLog(out)
    t0 = time.perf_counter()
    with _bar(steps, "finetune", quiet) as bar:
        result = finetune(agent, env, reach, steps, pretrained=True, seed=agent.cfg.seed, log=log, progress=bar.update)
    log.close()
    meta.update(
        phase="finetune",
        task=reach.name,
        finetune_skill=result["skill"],
        finetune_code=result["code"],
        finetune_settings=settings,
        finetune_steps=steps,
        finetune_seconds=round(time.perf_counter() - t0, 1),
        pretrained_run=str(run),
    )
    save_checkpoint(out, agent, meta)
    result |= {"out": str(out), "success_rate_target": SUCCESS_RATE}
    atomic_write_text(out / "finetune.json", json.dumps(result, indent=1))
    plot_finetune(
        out / "finetune.png",
        {"task": reach.name, "dist": Path(prior_paths(meta, None)[0]).name, "runs": {"vgsd": [result]}},
    )
    return result


def skills_run(
    run: str | Path,
    priors: Sequence[str | Path],
    out: str | Path | None = None,
    quiet: bool = True,
    centre_video: bool = False,
) -> dict:
    """Which skill q_enc gives each episode of ``priors`` (the one most of its frames read) and
    with what share of its frames; with the episode markers' labels beside them, read for this
    report only. Written to ``out`` as JSON where given.

    ``centre_video``: the features normalised per video, their mean over all of ``priors``'
    frames moved onto the prior's (the projection's origin). Another camera moves every frame's
    features much the same way, and a video of behaviours mixed as the prior's has the prior's
    mean; a video of one behaviour alone would be moved off it."""
    from vgsd_ros.evaluation.metrics import skill_task_report

    agent, _ = load_checkpoint(run)
    data = observed_prior(agent.cfg, run, priors, quiet)
    if centre_video:
        if data.kind != "features":
            raise ValueError(f"--centre-video: {', '.join(map(str, priors))} is not video (a run on {data.kind})")
        mean = np.concatenate(data.episodes).mean(0)
        data = data.mapped(lambda e: e - mean)
    episodes = [agent.episode_skill_share(frames) for frames in data.episodes]
    report = {
        "run": str(run),
        "prior": [str(p) for p in priors],
        "centre_video": centre_video,
        "episodes": [
            {"label": label, "skill": skill, "share": round(share, 4)}
            for label, (skill, share) in zip(data.labels, episodes)
        ],
    }
    report |= skill_task_report(report["episodes"])
    if out is not None:
        atomic_write_text(Path(out), json.dumps(report, indent=1))
    return report
