"""The ``vgsd`` command."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from vgsd_ros.data.pointmass_experts import DISTRIBUTIONS, MOVERS, PRIORS
from vgsd_ros.learning.config import CHECKPOINT_EVERY, EVAL_EPISODES_PER_SKILL
from vgsd_ros.paths import default_config_path

if TYPE_CHECKING:
    from vgsd_ros.evaluation.finetune_bench import BenchBudget


def _cmd_prior(args: argparse.Namespace) -> int:
    if args.episodes < 1:
        raise ValueError(f"--episodes: expected at least 1, got {args.episodes}")
    if args.env == "pointmass":
        from vgsd_ros.data.prior import write_pointmass_prior

        path = write_pointmass_prior(
            args.dist, args.episodes, args.out, storage=args.storage, seed=args.seed, mover=args.mover
        )
        print(f"wrote {args.episodes} {args.dist} episodes to {path}")
        return 0
    from tqdm import tqdm

    from vgsd_ros.data.camera_look import CameraLook
    from vgsd_ros.data.kitchen_prior import write_kitchen_prior
    from vgsd_ros.envs.kitchen import TASKS

    tasks = list(TASKS) if args.tasks == "all" else [t.strip() for t in args.tasks.split(",") if t.strip()]
    with tqdm(total=len(tasks) * args.episodes, desc="kitchen prior", unit="episode") as bar:
        report = write_kitchen_prior(
            tasks,
            args.episodes,
            args.out,
            width=args.width,
            height=args.height,
            compressed=args.compressed,
            storage=args.storage,
            seed=args.seed,
            steps=args.steps,
            camera=args.camera,
            video_only=args.video_only,
            look=CameraLook(args.pixel_shift, args.colour_gain, args.exposure),
            view_offset=args.view_offset,
            progress=bar.update,
        )
    for task, rate in report.rates().items():
        print(f"  {task:12s} expert success {report.successes[task]}/{report.episodes[task]} ({rate:.0%})")
    print(f"wrote {sum(report.episodes.values())} episodes, {report.frames} frames to {report.path}")
    if args.contact_sheet:
        from vgsd_ros.data.bag_reader import read_prior
        from vgsd_ros.evaluation.plots import contact_sheet

        video = read_prior(args.out, topic="camera/image_raw")
        first = {}
        for episode, label in zip(video.episodes, video.labels):
            first.setdefault(label, episode)
        contact_sheet(args.contact_sheet, list(first.values()), list(first))
        print(f"contact sheet: {args.contact_sheet}")
    return 0


def _numbers(kind: type, count: int):
    """An argparse type: ``count`` comma-separated numbers of ``kind``, as a tuple."""

    def parse(text: str) -> tuple:
        parts = [p.strip() for p in text.split(",")]
        try:
            values = tuple(kind(p) for p in parts)
        except ValueError:
            values = ()
        if len(values) != count:
            raise argparse.ArgumentTypeError(f"expected {count} comma-separated {kind.__name__} values, got {text!r}")
        return values

    return parse


def add_set_option(parser: argparse.ArgumentParser, help: str) -> None:
    """``--set KEY=VALUE``, repeatable (read by ``parse_overrides``)."""
    parser.add_argument("--set", action="append", metavar="KEY=VALUE", help=help)


def parse_overrides(pairs: list[str] | None) -> dict:
    """``--set KEY=VALUE`` items as a dict, each value read as YAML (so 0.05, true, [a, b]);
    1e-4 is a number too (YAML 1.1 reads an exponent without a decimal point as a string)."""
    import yaml

    from vgsd_ros.learning.config import exponent_number

    out = {}
    for item in pairs or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set: expected KEY=VALUE, got {item!r}")
        out[key] = exponent_number(yaml.safe_load(value))
    return out


def _cmd_pretrain(args: argparse.Namespace) -> int:
    from vgsd_ros.learning.config import load_config
    from vgsd_ros.pipeline import pretrain_run

    cfg = load_config(args.config or default_config_path(), parse_overrides(args.set))
    run = pretrain_run(cfg, args.prior, args.out, quiet=args.quiet, force=args.force)
    print(f"pretrained {run}")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from vgsd_ros.pipeline import train_run

    run = train_run(
        args.run,
        steps=args.steps,
        prior=args.prior,
        quiet=args.quiet,
        overrides=parse_overrides(args.set),
        actor=args.actor,
        actor_processes=args.actor_processes,
        checkpoint_every=args.checkpoint_every,
        workers=args.workers,
        cluster=args.cluster,
    )
    print(f"trained {run}")
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from vgsd_ros.pipeline import eval_run

    m = eval_run(
        args.run,
        args.out,
        args.episodes_per_skill,
        prior=args.prior,
        quiet=args.quiet,
        overrides=parse_overrides(args.set),
    )
    if "task_skill" in m:  # a kitchen run from pixels
        for s in m["skills"]:
            done = ", ".join(f"{t} {r:.0%}" for t, r in s["success_rate"].items() if r > 0) or "no task"
            # the site it moved the gripper most towards, and how near it came
            near = max(s["closest_m"], key=lambda t: s["start_m"][t] - s["closest_m"][t])
            print(
                f"  skill {s['skill']}: {done} ({s['episodes']} episodes); closest to {near}'s site: "
                f"{s['closest_m'][near]:.2f} m (from {s['start_m'][near]:.2f} m)"
            )
        print(
            f"{m['tasks_with_own_skill']} of {len(m['skills'][0]['success_rate'])} tasks achieved by a skill of "
            f"their own: {m['task_skill']}"
        )
        return 0
    print(json.dumps({k: m[k] for k in ("coverage", "consistency")}))
    for mode, info in m["modes"].items():
        print(f"  {mode:24s} skills {info['skills']}  best path distance {info['best_path_distance']:.3f} m")
    return 0


def _cmd_skills(args: argparse.Namespace) -> int:
    from vgsd_ros.pipeline import skills_run

    report = skills_run(args.run, args.prior, args.out, quiet=args.quiet, centre_video=args.centre_video)
    for label, t in sorted(report["tasks"].items()):
        print(
            f"  {label:16s} skill {t['skill']}  purity {t['purity']:.2f} ({t['episodes']} episodes, skills "
            f"{t['skills']})"
        )
    print(
        f"purity {report['purity']:.2f}; {len(report['own_skill'])} of {len(report['tasks'])} labels on a skill "
        "of their own"
    )
    print(f"wrote {len(report['episodes'])} episodes to {args.out}")
    return 0


def _cmd_finetune(args: argparse.Namespace) -> int:
    from vgsd_ros.learning.finetune import skill_text
    from vgsd_ros.pipeline import finetune_run

    settings = {}
    if args.bench_settings:
        from vgsd_ros.evaluation.finetune_bench import FULL

        settings = FULL.phase3()
    result = finetune_run(
        args.run,
        args.task,
        steps=args.steps,
        out=args.out,
        quiet=args.quiet,
        settings=settings | parse_overrides(args.set),
    )
    curve = ", ".join(f"{s}:{r:.2f}" for s, r in result["curve"])
    print(f"finetuned skill {skill_text(result['skill'], result['code'])} on {result['task']} → {result['out']}")
    print(f"  success rate by step: {curve}")
    print(
        f"  steps to {result['success_rate_target']:.0%} success: "
        f"{'not reached' if result['steps_to_success'] is None else result['steps_to_success']}"
        + (
            f" (after {result['selection_steps']} steps of trial rollouts choosing the skill)"
            if result["selection_steps"]
            else ""
        )
    )
    return 0


def _cmd_table1(args: argparse.Namespace) -> int:
    from vgsd_ros.evaluation.table1 import ABLATIONS, FULL, METHODS, QUICK, run_table

    methods = (
        args.methods.split(",") if args.methods else list(METHODS) + ([] if args.no_ablations else list(ABLATIONS))
    )
    dists = args.dists.split(",") if args.dists else list(DISTRIBUTIONS)
    seeds = list(range(args.seeds if args.seeds is not None else 1 if args.quick else 3))
    budget = QUICK if args.quick else FULL
    if args.steps:
        from dataclasses import replace

        budget = replace(budget, steps=args.steps)
    out = args.out or ("runs/table1_quick" if args.quick else "results")
    table = run_table(
        out,
        methods,
        dists,
        seeds,
        budget,
        jobs=args.jobs,
        finetune=not args.no_finetune,
        force=args.force,
        quiet=args.quiet,
        report_only=args.report,
        cluster=args.cluster,
    )
    print((Path(out) / "table1.md").read_text())
    print(f"wrote {out}/table1.md, table1.json, table1.png in {table['wall_seconds_this_call']:.0f} s")
    return 0


def _cmd_finetune_bench(args: argparse.Namespace) -> int:

    from vgsd_ros.evaluation.finetune_bench import FULL, METHODS, QUICK, TASKS, run_bench

    if args.env == "kitchen":
        return _kitchen_finetune_bench(args)
    if args.skills:
        raise ValueError("--skills: the kitchen bench's (--env kitchen); PointMass's skills are trained by the bench")
    methods = args.methods.split(",") if args.methods else list(METHODS)
    names = args.tasks.split(",") if args.tasks else list(TASKS)
    if unknown := [n for n in names if n not in TASKS]:
        raise ValueError(f"--tasks: unknown {unknown}; expected from {list(TASKS)}")
    tasks = {n: TASKS[n] for n in names}
    seeds, budget, out = _bench_run_options(args, QUICK, FULL)
    bench = run_bench(
        out,
        methods,
        seeds,
        budget,
        tasks,
        jobs=args.jobs,
        force=args.force,
        quiet=args.quiet,
        cluster=args.cluster,
        report_only=args.report,
    )
    print((Path(out) / "finetune.md").read_text())
    print(f"wrote {out}/finetune.md, finetune.json, finetune.png in {bench['wall_seconds_this_call']:.0f} s")
    return 0


def _bench_run_options(
    args: argparse.Namespace, quick: BenchBudget, full: BenchBudget
) -> tuple[list[int], BenchBudget, str]:
    """A finetuning bench's seeds, budget (``quick`` or ``full``, then --steps and --set) and output directory."""
    from dataclasses import replace

    from vgsd_ros.evaluation.finetune_bench import with_settings

    seeds = list(range(args.seeds if args.seeds is not None else 1 if args.quick else 3))
    budget = quick if args.quick else full
    if args.steps:
        budget = replace(budget, steps=args.steps)
    budget = with_settings(budget, parse_overrides(args.set))
    return seeds, budget, args.out or ("runs/finetune_quick" if args.quick else "results")


def _kitchen_finetune_bench(args: argparse.Namespace) -> int:
    from vgsd_ros.evaluation.finetune_bench import shipped_budget
    from vgsd_ros.evaluation.kitchen_finetune import KITCHEN_QUICK, METHODS, run_kitchen_bench

    seeds, budget, out = _bench_run_options(args, KITCHEN_QUICK, shipped_budget("kitchen_finetune_bench"))
    bench = run_kitchen_bench(
        out,
        args.methods.split(",") if args.methods else list(METHODS),
        seeds,
        budget,
        args.tasks.split(",") if args.tasks else None,
        skills=args.skills,
        jobs=args.jobs,
        force=args.force,
        quiet=args.quiet,
        cluster=args.cluster,
        report_only=args.report,
    )
    print((Path(out) / "kitchen_finetune.md").read_text())
    print(
        f"wrote {out}/kitchen_finetune.md, kitchen_finetune.json, kitchen_finetune.png in "
        f"{bench['wall_seconds_this_call']:.0f} s"
    )
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from vgsd_ros.demo import run_demo

    return run_demo(args)


def _cmd_fleet(args: argparse.Namespace) -> int:
    from vgsd_ros.fleet import run_fleet
    from vgsd_ros.paths import shipped_path

    report = run_fleet(
        args.robots,
        Path(args.checkpoint) if args.checkpoint else shipped_path("checkpoints/pointmass_cardinal"),
        Path(args.out),
        args.steps,
        trainer_params=parse_overrides(args.set),
        stop_robot=args.stop_robot,
        stop_after=args.stop_after,
        restart_after=args.restart_after,
        quiet=args.quiet,
    )
    by_robot = ", ".join(f"{k} {v}" for k, v in report["env_steps_by_robot"].items())
    print(
        f"fleet of {report['robots']}: {report['env_steps']} env steps learnt ({by_robot}); the learner received "
        f"{report['learner_env_steps_per_s']:.1f} env steps/s once learning; run {report['run']}; "
        f"{args.out}/fleet.json"
    )
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from vgsd_ros.bench import run_bench

    return run_bench(args)


def add_comparison_options(parser: argparse.ArgumentParser, methods: str, quick_dir: str) -> None:
    """The options ``table1`` and ``finetune-bench`` share: budget, seeds, methods, jobs, output."""
    parser.add_argument("--quick", action="store_true", help="a tiny budget, one seed: checks that everything runs")
    parser.add_argument("--seeds", type=int, help="seeds 0..N-1 (default 3; 1 with --quick)")
    parser.add_argument("--methods", help=f"comma-separated (default: {methods})")
    parser.add_argument(
        "--jobs", type=int, default=2, help="cells run side by side (each gets cores/jobs torch threads)"
    )
    parser.add_argument("--force", action="store_true", help="rerun cells already done with this budget")
    parser.add_argument(
        "--cluster",
        metavar="ray|ray://HOST:PORT",
        help="run each cell as a Ray task: on a local Ray (ray) or a cluster's (docs/cluster.md); default: --jobs "
        "processes here",
    )
    parser.add_argument("--out", help=f"results directory (default results/, or runs/{quick_dir} with --quick)")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="vgsd", description="Video-guided skill discovery for ROS 2 robots.")
    sub = p.add_subparsers(dest="command", required=True)

    pr = sub.add_parser("prior", help="prior data from scripted experts, to a bag")
    pr.add_argument("env", choices=["pointmass", "kitchen"])
    pr.add_argument(
        "--dist",
        default="cardinal",
        choices=PRIORS,
        help="pointmass (rays, arcs, returns: modes at angles drawn from --seed)",
    )
    pr.add_argument(
        "--mover",
        default="robot",
        choices=MOVERS,
        help="pointmass: who moves in the prior, the robot with its own commands or a free mover gliding "
        "straight at any angle",
    )
    pr.add_argument("--tasks", default="all", help="kitchen: comma-separated task names, or all")
    pr.add_argument("--width", type=int, default=84, help="kitchen image width")
    pr.add_argument("--height", type=int, default=84, help="kitchen image height")
    pr.add_argument("--compressed", choices=["png", "jpeg"], help="kitchen: CompressedImage instead of Image")
    pr.add_argument("--camera", default="default", help="kitchen: 'default' or a camera of the model")
    pr.add_argument(
        "--steps", type=int, help="kitchen: control steps per episode (default: each task's own: 50, ldoor_open 60)"
    )
    pr.add_argument(
        "--video-only",
        action="store_true",
        help="kitchen: only the camera topics and the markers (no joint_states, object_states)",
    )
    pr.add_argument(
        "--pixel-shift",
        type=_numbers(int, 2),
        default=(0, 0),
        metavar="DX,DY",
        help="kitchen: record through another camera: the image moved DX pixels right, DY down "
        "(--pixel-shift=-2,1 where a value is negative)",
    )
    pr.add_argument(
        "--colour-gain",
        type=_numbers(float, 3),
        default=(1.0, 1.0, 1.0),
        metavar="R,G,B",
        help="kitchen: another camera's colour balance, a factor per channel",
    )
    pr.add_argument("--exposure", type=float, default=1.0, help="kitchen: another camera's exposure, a factor")
    pr.add_argument(
        "--view-offset",
        type=_numbers(float, 2),
        default=(0.0, 0.0),
        metavar="AZ,EL",
        help="kitchen: the default view turned by AZ degrees of azimuth and EL of elevation (--view-offset=-1,2)",
    )
    pr.add_argument("--contact-sheet", help="kitchen: also write a PNG of frames from each task's first episode")
    pr.add_argument("--episodes", type=int, default=40, help="pointmass: in all; kitchen: per task")
    pr.add_argument("--out", required=True)
    pr.add_argument("--storage", default="mcap", choices=["mcap", "sqlite3"])
    pr.add_argument("--seed", type=int, default=0)
    pr.set_defaults(func=_cmd_prior)

    pt = sub.add_parser("pretrain", help="phase 1: skills and value model from prior bags")
    pt.add_argument("--config", help="ROS 2 parameter file (default config/pointmass.yaml)")
    pt.add_argument("--prior", nargs="+", required=True)
    pt.add_argument("--out", required=True)
    pt.add_argument("--force", action="store_true", help="pretrain over a run already in --out (its model is replaced)")
    add_set_option(pt, "override one parameter")
    pt.set_defaults(func=_cmd_pretrain)

    tr = sub.add_parser("train", help="phase 2: skill acquisition")
    tr.add_argument("--run", required=True)
    tr.add_argument("--steps", type=int)
    tr.add_argument("--prior", nargs="+", help="prior bags (default: the run's)")
    tr.add_argument(
        "--actor",
        default="auto",
        metavar="auto|process|inline",
        help="act in processes of their own while this one learns (auto: for video runs, whose steps render and "
        "encode)",
    )
    tr.add_argument(
        "--actor-processes",
        type=int,
        metavar="N",
        help="with the actor in processes of its own: how many (default 2: on 2 cores a second one fills the "
        "learner's waits)",
    )
    tr.add_argument(
        "--workers",
        type=int,
        default=0,
        metavar="N",
        help="act in N simulator workers on Ray (stepping, rendering, encoding) beside this learner, instead of "
        "--actor (the cluster extra)",
    )
    tr.add_argument(
        "--cluster",
        default="ray",
        metavar="ray|ray://HOST:PORT",
        help="with --workers: a local Ray (default) or a cluster's (docs/cluster.md)",
    )
    tr.add_argument(
        "--checkpoint-every",
        type=int,
        default=CHECKPOINT_EVERY,
        metavar="N",
        help=f"save the model and the replay every N env steps, so a stopped run continues from there; 0: at the "
        f"end only (default {CHECKPOINT_EVERY})",
    )
    add_set_option(tr, "override one phase 2 parameter (after the run's config.yaml)")
    tr.set_defaults(func=_cmd_train)

    ev = sub.add_parser("eval", help="rollouts per skill, metrics and a plot")
    ev.add_argument("--run", required=True)
    ev.add_argument("--out", required=True)
    ev.add_argument("--episodes-per-skill", type=int, help=f"default {EVAL_EPISODES_PER_SKILL}")
    ev.add_argument("--prior", nargs="+", help="labelled prior bags (default: the run's)")
    add_set_option(ev, "override a saved setting for these rollouts only")
    ev.set_defaults(func=_cmd_eval)

    sk = sub.add_parser("skills", help="the skill of each episode of a bag, beside its marker's label, as JSON")
    sk.add_argument("--run", required=True)
    sk.add_argument("--prior", nargs="+", required=True, help="bags with episode markers (read for the report only)")
    sk.add_argument("--out", required=True, help="JSON file to write")
    sk.add_argument(
        "--centre-video",
        action="store_true",
        help="video from a camera that is not the prior's: its features centred where the prior's are "
        "(for a video of several behaviours, as the prior; docs/kitchen.md)",
    )
    sk.set_defaults(func=_cmd_skills)

    ft = sub.add_parser("finetune", help="phase 3: finetune the learned skills to a task")
    ft.add_argument("--run", required=True)
    ft.add_argument(
        "--task",
        required=True,
        help="PointMass: reach:X,Y (optionally ,r=R): end each episode within R m (0.1) of (X, Y); "
        "then ;avoid:X,Y,r=R (any number): never enter those discs. Kitchen: a task's name (micro_open, "
        "ldoor_open, ...): rewarded for each step its object is at the goal, from object_states",
    )
    ft.add_argument("--steps", type=int, default=10000)
    ft.add_argument("--out", help="run directory for the finetuned model (default RUN/finetune)")
    ft.add_argument(
        "--bench-settings",
        action="store_true",
        help="phase 3 as vgsd finetune-bench runs it (a fresh critic, the seed phase's code search, ...)",
    )
    ft.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="a phase-3 setting of the config (finetune_keep, finetune_seed, finetune_stddev, ...), after "
        "--bench-settings",
    )
    ft.set_defaults(func=_cmd_finetune)

    t1 = sub.add_parser("table1", help="PointMass: all methods x prior distributions, several seeds")
    add_comparison_options(t1, "all and the ablations", "table1_quick")
    t1.add_argument("--dists", help="comma-separated prior distributions (default: all)")
    t1.add_argument(
        "--steps", type=int, help="phase 2 environment steps for every method (default: VGSD's train_steps)"
    )
    t1.add_argument("--no-ablations", action="store_true")
    t1.add_argument("--no-finetune", action="store_true")
    t1.add_argument("--report", action="store_true", help="run nothing: write the table from the cells already done")
    t1.set_defaults(func=_cmd_table1)

    fb = sub.add_parser(
        "finetune-bench",
        help="finetuning from the skills against scratch: PointMass's tasks off the prior's modes (every method), "
        "or each kitchen task (--env kitchen); several seeds",
    )
    add_comparison_options(fb, "vgsd,diayn,gcrl,scratch (kitchen: vgsd,scratch)", "finetune_quick")
    fb.add_argument("--env", choices=["pointmass", "kitchen"], default="pointmass")
    fb.add_argument(
        "--tasks", help="comma-separated task names (default: all of finetune_bench.TASKS, or the kitchen's six)"
    )
    fb.add_argument(
        "--skills",
        help="--env kitchen: where each seed's skills are (seed_S run directories; trained there where missing; "
        "default OUT/kitchen_finetune/skills)",
    )
    fb.add_argument("--steps", type=int, help="finetuning environment steps per task (default 15000; kitchen 5000)")
    fb.add_argument("--report", action="store_true", help="run nothing: write the summary from the cells already done")
    fb.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="a field of the bench's budget (finetune_bench.BenchBudget: finetune_seed, seed_frames, eval_every, ...)",
    )
    fb.set_defaults(func=_cmd_finetune_bench)

    dm = sub.add_parser("demo", help="the main job: the node graph switching skills")
    dm.add_argument("--checkpoint", help="run directory (default: the shipped one)")
    dm.add_argument("--prior", help="prior bag to match against (default: the run's)")
    dm.add_argument("--out", default="demo_out")
    dm.add_argument("--rate-hz", type=float, help="sim rate (default: real time, 10 Hz PointMass, 12.5 Hz kitchen)")
    dm.set_defaults(func=_cmd_demo)

    fl = sub.add_parser("fleet", help="phase 2 with N robots feeding one learner over DDS, on this machine")
    fl.add_argument("--robots", type=int, default=2, help="robots /robot_1 … /robot_N (default 2)")
    fl.add_argument("--checkpoint", help="the pretrained run to continue (default: the shipped PointMass one)")
    fl.add_argument("--steps", type=int, default=3000, help="env steps in all, every robot's together (default 3000)")
    fl.add_argument("--out", default="runs/fleet", help="the learner's run (OUT/run), logs, fleet.json")
    add_set_option(fl, "a trainer_node parameter (a hyperparameter, robot_timeout_s, weights_every_episodes, ...)")
    fl.add_argument("--stop-robot", type=int, metavar="I", help="stop robot I's sim_node during the run")
    fl.add_argument(
        "--stop-after", type=int, default=500, metavar="S", help="... once the learner has S env steps (default 500)"
    )
    fl.add_argument("--restart-after", type=int, metavar="R", help="... and start it again R env steps later")
    fl.add_argument("--quiet", action="store_true", help="no progress bar")
    fl.set_defaults(func=_cmd_fleet)

    be = sub.add_parser("bench", help="the performance report")
    be.add_argument("--out", default=None, help="write the report as JSON here too")
    sections = "adapters, pointmass, learning, kitchen, pretrain_scaling, fleet, workers"
    be.add_argument("--only", help=f"comma-separated sections: {sections}")
    be.set_defaults(func=_cmd_bench)

    for sp in (pt, tr, ev, sk, ft, t1, fb):
        sp.add_argument("--quiet", action="store_true", help="no progress bars")
    return p


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    # One torch thread unless OMP_NUM_THREADS says otherwise, as the nodes do (torch_threads):
    # on this project's 2-core machines two threads beside other work made phase 2 5x slower
    # (0.7 env steps/s against 3.6). Read by torch at import, which comes after this.
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, FileExistsError) as exc:
        print(f"vgsd {args.command}: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        # an --out under a file, on a read-only disk, a full disk: what could not be written, and why
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"vgsd {args.command}: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
