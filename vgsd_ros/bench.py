"""``vgsd bench``: the performance report (message adapters, simulator, learning updates)."""

from __future__ import annotations

import contextlib
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np


def timeit(fn: Callable[[], object], min_time: float = 0.3, repeat: int = 5) -> float:
    """Best-of-``repeat`` mean seconds per call, each batch running at least ``min_time``."""
    fn()
    n = 1
    while True:
        t = time.perf_counter()
        for _ in range(n):
            fn()
        if time.perf_counter() - t > min_time / repeat:
            break
        n *= 2
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t) / n)
    return best


def percentile_ms(fn: Callable[[], object], q: float, calls: int = 2000) -> float:
    """The ``q``-th percentile of one call's time in milliseconds over ``calls`` calls (a
    real-time budget is a bound on the slow calls, not on the mean)."""
    fn()
    times = np.empty(calls)
    for i in range(calls):
        t = time.perf_counter()
        fn()
        times[i] = time.perf_counter() - t
    return float(np.percentile(times, q) * 1e3)


def bench_adapters() -> dict[str, float]:
    from msg_adapters import array_to_image, image_to_array, rclpy_types, rosbags_types

    out = {}
    for label, types in (("rclpy", rclpy_types()), ("rosbags", rosbags_types())):
        for h, w in ((224, 224), (480, 640)):
            img = np.random.default_rng(0).integers(0, 255, (h, w, 3), dtype=np.uint8)
            msg = array_to_image(img, types)
            bgr = array_to_image(img[:, :, ::-1].copy(), types, encoding="bgr8")
            out[f"{label} array_to_image {w}x{h} ms"] = timeit(lambda: array_to_image(img, types)) * 1e3
            out[f"{label} image_to_array {w}x{h} ms"] = timeit(lambda: image_to_array(msg)) * 1e3
            out[f"{label} image_to_array bgr8->rgb contiguous {w}x{h} ms"] = (
                timeit(lambda: np.ascontiguousarray(image_to_array(bgr))) * 1e3
            )
            out[f"{label} memcpy {w}x{h} ms (floor)"] = timeit(lambda: img.copy()) * 1e3
    return out


def bench_pointmass() -> dict[str, float]:
    from vgsd_ros.envs import make_env

    env = make_env("pointmass")
    env.reset(seed=0)
    a = np.array([0.5, -0.5])
    return {
        "pointmass step us": timeit(lambda: env.step(a)) * 1e6,
        "pointmass render 64x64 ms": timeit(lambda: env.render(64, 64)) * 1e3,
    }


def bench_learning() -> dict[str, float]:
    import torch

    from vgsd_ros.data.pairs import EpisodeIndex
    from vgsd_ros.data.prior import pointmass_prior_episodes
    from vgsd_ros.data.replay import EpisodeReplay
    from vgsd_ros.envs.pointmass import PointMass
    from vgsd_ros.learning.agent import VGSDAgent
    from vgsd_ros.learning.baselines import make_baseline
    from vgsd_ros.learning.config import load_config
    from vgsd_ros.paths import default_config_path

    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    cfg = load_config(default_config_path())  # what `vgsd pretrain` and `vgsd table1` train with
    episodes, _ = pointmass_prior_episodes("cardinal", 16)
    index = EpisodeIndex(episodes)
    agent = VGSDAgent(cfg, 2, 2)
    agent.fit_normalizer(index)
    wide = VGSDAgent(cfg.updated({"policy_hidden": 0}), 2, 2)  # DDPG as wide as the phase-1 models
    wide.fit_normalizer(index)
    # a baseline's update is the DDPG core alone: what the width buys Table 1's baseline cells
    gcrl = {c.policy_width: make_baseline("gcrl", c, index, 2) for c in (cfg, wide.cfg)}
    recent = np.zeros((cfg.reward_horizon, 2))
    replay = EpisodeReplay(10000, 50, 2, 2)
    for e in episodes:
        replay.add_episode(e.astype(np.float32), rng.uniform(-1, 1, (50, 2)), int(rng.integers(cfg.num_skills)))
    # the prior's episodes as demonstrations, as vgsd train gives them (demo_fraction of each batch)
    demos = np.stack(episodes).astype(np.float32)
    env = PointMass()
    commands = np.stack([env.commands_between(e) for e in demos]).astype(np.float32)
    for learner in (agent, wide):
        learner.use_prior_demos(demos, commands)
        learner.label_demos(replay, rng)
    return {
        "skill step ms": timeit(lambda: agent.discovery.skill_step(index, rng)) * 1e3,
        "value step ms": timeit(lambda: agent.value_training.value_step(index, rng)) * 1e3,
        f"ddpg update ms (width {cfg.policy_width})": timeit(lambda: agent.update(replay, rng)) * 1e3,
        f"ddpg update ms (width {wide.cfg.policy_width})": timeit(lambda: wide.update(replay, rng)) * 1e3,
        **{f"gcrl update ms (width {w})": timeit(lambda g=g: g.update(replay, rng)) * 1e3 for w, g in gcrl.items()},
        "act ms (the actor)": timeit(lambda: agent.act(recent, 0)) * 1e3,
        "act ms p99 (the actor)": percentile_ms(lambda: agent.act(recent, 0), 99),
        "torch threads": float(torch.get_num_threads()),
    }


def bench_kitchen() -> dict[str, float]:
    """A video run's phase-2 step in the kitchen, split (physics, rendering, encoding, the actor, a
    DDPG update), today's way and the way before: full visual geometry and the encoder's modules.
    Then phase 2 itself, measured (``kitchen_phase2_rates``)."""
    import torch

    from vgsd_ros.data.replay import EpisodeReplay
    from vgsd_ros.envs.kitchen import Kitchen
    from vgsd_ros.learning.agent import VGSDAgent
    from vgsd_ros.learning.config import load_config
    from vgsd_ros.learning.encoders import encoder_for
    from vgsd_ros.learning.frame_features import FeatureProjection, FrameObserver
    from vgsd_ros.paths import shipped_path

    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    cfg = load_config(shipped_path("config/kitchen.yaml"))
    env, full = Kitchen(), Kitchen(lean_geometry=False)
    env.reset(seed=0)
    frames = []
    for _ in range(cfg.feature_dim + 8):  # a projection of the right size, fitted on frames of this kitchen
        env.step(rng.uniform(-1, 1, 9))
        frames.append(env.render(84, 84))
    encoder = encoder_for(cfg)
    observer = FrameObserver(
        encoder, FeatureProjection.fit(encoder(np.stack(frames)), cfg.feature_dim, encoder.identity)
    )
    obs_dim = cfg.feature_dim + len(env.joint_names)
    agent = VGSDAgent(cfg, obs_dim, 9, reward_dim=cfg.feature_dim)
    replay = EpisodeReplay(5000, env.episode_length, obs_dim, 9)
    for _ in range(20):
        replay.add_episode(
            rng.normal(size=(env.episode_length + 1, obs_dim)).astype(np.float32),
            rng.uniform(-1, 1, (env.episode_length, 9)),
            int(rng.integers(cfg.num_skills)),
        )
    a, frame = np.zeros(9), frames[-1]
    recent = np.zeros((agent.act_history, obs_dim))
    size = f"{encoder.name}, {cfg.encoder_size or 84} px"

    def encode_eager():
        encoder.folded = False
        try:
            return observer(frame)
        finally:
            encoder.folded = True

    out = {
        "kitchen physics step ms": timeit(lambda: env.step(a)) * 1e3,
        "kitchen render 84x84 ms (full visual geometry: before)": timeit(lambda: full.render(84, 84)) * 1e3,
        "kitchen render 84x84 ms (lean visual geometry)": timeit(lambda: env.render(84, 84)) * 1e3,
        f"kitchen encode + project ms ({size}, modules: before)": timeit(encode_eager) * 1e3,
        f"kitchen encode + project ms ({size}, batch norms folded)": timeit(lambda: observer(frame)) * 1e3,
        f"kitchen act ms (actor, {obs_dim} x {agent.act_history} inputs)": timeit(lambda: agent.act(recent, 0)) * 1e3,
        "kitchen ddpg update ms": timeit(lambda: agent.update(replay, rng)) * 1e3,
    }
    env.close()
    full.close()
    return out | kitchen_phase2_rates()


#: the ways phase 2 is measured: (label, lean visual geometry and folded encoder, actor processes)
PHASE2_PATHS = (
    ("before: one process, full geometry, encoder modules", False, None),
    ("one process, lean geometry, folded encoder", True, None),
    ("one actor process, lean geometry, folded encoder", True, ("process", 1)),
    ("now: two actor processes, lean geometry, folded encoder", True, ("process", 2)),
)
WORKER_PATHS = (
    ("one process", True, None),
    ("1 simulator worker on Ray", True, ("ray", 1)),
    ("2 simulator workers on Ray", True, ("ray", 2)),
)


def kitchen_phase2_rates(
    steps: int = 1500, paths: tuple = PHASE2_PATHS, ratio: str = "now / before"
) -> dict[str, float]:
    """``vgsd train``'s phase 2 on a copy of the shipped kitchen run (past its seed phase, so
    every episode is followed by its updates, the prior's demonstrations in every batch), env
    steps a second over ``steps`` steps, for each of ``paths`` (label, lean geometry, actors:
    None for one process, or ("process" | "ray", how many)) one after the other in this
    process; and ``ratio``, the last's against the first's. Not counted, for every path alike: the
    actors' start (seconds) and a first episode with its updates, which also bring the reward
    terms of the saved replay's 20 000 states up to date (once per resumed run)."""
    import shutil
    import tempfile

    from vgsd_ros.envs.kitchen import KITCHEN_EPISODE_LENGTH
    from vgsd_ros.learning.encoders import encoder_for
    from vgsd_ros.learning.train import train_skills
    from vgsd_ros.paths import resolve_shipped, shipped_path
    from vgsd_ros.pipeline import phase2_of

    source = shipped_path("checkpoints/kitchen")
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, lean, actors in paths:
            run = Path(tmp) / "run"
            shutil.rmtree(run, ignore_errors=True)
            shutil.copytree(source, run, ignore=shutil.ignore_patterns("tb", "log.jsonl"))
            prior = [resolve_shipped(p) for p in json.loads((run / "run.json").read_text())["prior"]]
            # room for the warm-up episode
            p = phase2_of(run, steps + KITCHEN_EPISODE_LENGTH, prior, lean_geometry=lean)
            encoder = encoder_for(p.agent.cfg)
            encoder.folded = lean
            if actors is None:
                acting = contextlib.nullcontext()
            else:
                kind, n = actors
                acting = p.actor_pool(n) if kind == "process" else p.ray_workers(n)
            try:
                with acting as actor:
                    T = p.env.episode_length
                    replay = train_skills(p.agent, p.env, p.prior, T, start_step=p.start, replay=p.replay, actor=actor)
                    t = time.perf_counter()
                    train_skills(p.agent, p.env, p.prior, steps, start_step=p.start + T, replay=replay, actor=actor)
                    out[f"kitchen phase-2 env steps/s ({label})"] = steps / (time.perf_counter() - t)
            finally:
                encoder.folded = True
                p.env.close()
    rates = list(out.values())
    out[f"kitchen phase-2 speed-up ({ratio}, measured side by side)"] = rates[-1] / rates[0]
    return out


def bench_workers(steps: int = 1000) -> dict[str, float]:
    """``vgsd train --workers N`` in the kitchen: phase 2 with 1 and 2 simulator workers on a
    local Ray against the one-process path, in one run (``kitchen_phase2_rates``)."""
    return kitchen_phase2_rates(steps, WORKER_PATHS, "2 workers / one process")


FLEET_SIZES = (1, 2, 4)


def bench_fleet(sizes: tuple[int, ...] = FLEET_SIZES, steps: int = 2000) -> dict[str, float]:
    """``vgsd fleet`` (PointMass, the shipped run, every sim in lockstep): env steps a second the
    one learner receives once it learns, with each number of robots, one after the other in
    this run; and each against one robot's."""
    import tempfile

    from vgsd_ros.fleet import run_fleet
    from vgsd_ros.paths import shipped_path

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            report = run_fleet(
                n,
                shipped_path("checkpoints/pointmass_cardinal"),
                Path(tmp) / f"fleet_{n}",
                steps,
                trainer_params={"seed_frames": steps // 8},
                quiet=True,
            )
            out[f"fleet learner env steps/s ({n} robot{'s' if n > 1 else ''})"] = report["learner_env_steps_per_s"]
    one = out[next(iter(out))]
    for n in sizes[1:]:
        out[f"fleet speed-up ({n} robots / 1)"] = out[f"fleet learner env steps/s ({n} robots)"] / max(one, 1e-9)
    return out


def _pretrain_at_scale(episodes: int, steps: int, queue) -> None:
    """Pretrain on ``episodes`` random-walk episodes of 51 PointMass-like states (in a process of
    its own, so that its peak memory is its own); puts (seconds, peak RSS in MB, RSS in MB before
    pretraining: the interpreter, torch and the data) on ``queue``."""
    import resource

    import numpy as np
    import torch

    from vgsd_ros.learning.config import VGSDConfig
    from vgsd_ros.learning.pretrain import pretrain

    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    data = [np.cumsum(rng.normal(0, 0.02, (51, 2)), 0) for _ in range(episodes)]
    before_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t = time.perf_counter()
    pretrain(VGSDConfig(pretrain_steps=steps), data, 2)
    queue.put((time.perf_counter() - t, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, before_mb))


def bench_pretrain_scaling(sizes: tuple[int, int] = (1000, 10000), steps: int = 300) -> dict[str, float]:
    """Pretraining's wall time and peak memory at two prior sizes: both must grow no faster than
    the prior (the skill merge once compared every pair of episodes)."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    seconds, added_mb = {}, {}
    for n in sizes:
        queue = ctx.Queue()
        proc = ctx.Process(target=_pretrain_at_scale, args=(n, steps, queue))
        proc.start()
        seconds[n], peak_mb, before_mb = queue.get()
        proc.join()
        added_mb[n] = peak_mb - before_mb
    out = {}
    for n in sizes:
        out[f"pretrain {n} episodes s ({steps} steps)"] = seconds[n]
        out[f"pretrain {n} episodes MB added (peak over before)"] = added_mb[n]
    small, big = sizes
    out[f"time ratio {big} / {small} episodes (at most {big // small})"] = seconds[big] / seconds[small]
    if added_mb[small] > 0:  # the small prior may need no more than the imports' peak: no ratio then
        out[f"memory ratio {big} / {small} episodes (at most {big // small})"] = added_mb[big] / added_mb[small]
    return out


#: what a fresh process does before its work starts: torch alone, loading the shipped PointMass
#: checkpoint and acting once (a policy or reward node, ``vgsd eval``), building an agent and
#: taking its first optimiser step (``vgsd pretrain``, a benchmark cell, a trainer node)
STARTUP_SNIPPETS = {
    "import torch": "import torch",
    "load a checkpoint and act": (
        "import numpy as np\n"
        "from vgsd_ros.learning.checkpoint import load_checkpoint\n"
        "from vgsd_ros.paths import shipped_path\n"
        "agent, _ = load_checkpoint(shipped_path('checkpoints/pointmass_cardinal'))\n"
        "agent.act(np.zeros((agent.cfg.reward_horizon, 2)), agent.eval_skills()[0])"
    ),
    "build an agent and take a skill step": (
        "import numpy as np\n"
        "from vgsd_ros.data.pairs import EpisodeIndex\n"
        "from vgsd_ros.learning.agent import VGSDAgent\n"
        "from vgsd_ros.learning.config import load_config\n"
        "from vgsd_ros.paths import default_config_path\n"
        "index = EpisodeIndex([np.linspace([0, 0], [s, 0.5], 20).astype(np.float32) for s in (-0.8, 0.8)])\n"
        "agent = VGSDAgent(load_config(default_config_path()), 2, 2)\n"
        "agent.fit_normalizer(index)\n"
        "agent.discovery.skill_step(index, np.random.default_rng(0))"
    ),
}


def startup_probe(name: str) -> str:
    """``STARTUP_SNIPPETS[name]``, then a line printing whether it imported ``torch._dynamo``."""
    return STARTUP_SNIPPETS[name] + "\nimport sys\nprint('torch._dynamo' in sys.modules)"


def bench_startup(repeat: int = 3) -> dict[str, float]:
    """Seconds from a fresh interpreter to the end of each ``STARTUP_SNIPPETS`` (best of
    ``repeat``, one torch thread), and how many of them imported ``torch._dynamo``."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    out: dict[str, float] = {}
    dynamo = 0
    for name in STARTUP_SNIPPETS:
        probe = startup_probe(name)
        best = float("inf")
        for _ in range(repeat):
            t0 = time.perf_counter()
            run = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, check=True)
            best = min(best, time.perf_counter() - t0)
        dynamo += run.stdout.strip().endswith("True")
        out[f"{name} s"] = best
    out["of them importing torch._dynamo"] = float(dynamo)
    return out


def run_bench(args) -> int:
    report = {}
    sections = [
        ("adapters", bench_adapters),
        ("pointmass", bench_pointmass),
        ("learning", bench_learning),
        ("startup", bench_startup),
        ("kitchen", bench_kitchen),
        ("pretrain_scaling", bench_pretrain_scaling),
        ("fleet", bench_fleet),
        ("workers", bench_workers),
    ]
    if args.only:
        sections = [(n, fn) for n, fn in sections if n in args.only.split(",")]
    for name, fn in sections:
        report[name] = {k: round(v, 4) for k, v in fn().items()}
        print(f"## {name}")
        for k, v in report[name].items():
            print(f"  {k:55s} {v:10.4f}")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(report, f, indent=2)
    return 0
