"""The ``train`` and ``evaluate`` subcommands of ``logpush``."""
from __future__ import annotations

from logpush_env.registration import ENV_IDS

from .evaluation.runs import add_iterate_option
from .executor import add_executor_arguments
from .rl.hyperparams import ALGORITHMS, parse_overrides

TRAIN_ALGOS = ALGORITHMS + ("shac", "apg", "bc", "diffusion", "diffusion_pusht", "dagger", "pose_reader",
                             "keypoint_reader")
COMPILED_ALGOS = ("ppo", "sac")  # agents.compiled_rl.hyperparams.ALGOS (not imported here: it imports rejax)
READER_ALGOS = ("pose_reader", "keypoint_reader")  # readers of the state off frames, ahead of a --state-policy


def _train(args) -> dict:
    compiled = args.backend == "rejax"
    if compiled and args.algo not in COMPILED_ALGOS:
        raise ValueError(f"--backend rejax trains --algo {' or '.join(COMPILED_ALGOS)}, not {args.algo}")
    if args.randomise and args.algo not in ("dagger", "shac", "apg") and not compiled:
        raise ValueError(f"--randomise goes with --algo dagger, shac or apg (or --backend rejax), not {args.algo}")
    if (args.expert is None) == (args.algo == "dagger"):
        raise ValueError("--expert (a stored teacher) goes with --algo dagger, and --algo dagger needs it")
    if args.algo == "dagger":
        from .teaching.student_training import train_student

        from .evaluation.suites import preset_of
        from .teaching.teacher import PLANNER_EXPERTS

        planner = args.expert in PLANNER_EXPERTS
        if args.planner_option and not planner:
            raise ValueError("--planner-option goes with a planner --expert (ilqr, mppi)")
        settings = _with_randomise(parse_overrides(args.hp), args.randomise)
        summary = train_student(args.expert, args.out, obs_type=args.obs_type, seed=args.seed, iterate=args.iterate,
                                preset=preset_of(args.env) if planner else None,
                                planner_options=parse_overrides(args.planner_option), progress=not args.no_progress,
                                **settings)
        return {k: v for k, v in summary.items() if k != "history"}
    if (args.state_policy is None) == (args.algo in READER_ALGOS):
        raise ValueError("--state-policy (a stored policy on the state) goes with --algo pose_reader or "
                         "keypoint_reader, and they need it")
    if args.algo in READER_ALGOS:
        from .perception.keypoint_reader import train_keypoint_reader
        from .models import load_agent
        from .perception.pose_reader import assemble_reader

        make = assemble_reader if args.algo == "pose_reader" else train_keypoint_reader
        return make(load_agent(args.state_policy), args.state_policy, args.out, seed=args.seed,
                    progress=not args.no_progress, **parse_overrides(args.hp))
    if args.algo == "bc":
        from .imitation.bc import train_bc

        return train_bc(args.dataset, args.out, seed=args.seed, progress=not args.no_progress,
                        obs_type=args.obs_type, **parse_overrides(args.hp))
    if args.algo == "diffusion_pusht":
        from .imitation.pusht_policy import train_pusht_diffusion

        return train_pusht_diffusion(args.dataset, args.out, seed=args.seed, progress=not args.no_progress,
                                     **parse_overrides(args.hp))
    if args.algo == "diffusion":
        from .imitation.diffusion import train_diffusion

        return train_diffusion(args.dataset, args.out, seed=args.seed, progress=not args.no_progress,
                               obs_type=args.obs_type, **parse_overrides(args.hp))
    if args.timesteps is None:
        raise ValueError(f"--algo {args.algo} needs --timesteps (env steps, all copies together)")
    kwargs = dict(n_envs=args.n_envs, rho=args.rho, rho_start=args.rho_start,
                  curriculum_fraction=args.curriculum_fraction,
                  overrides=_with_randomise(parse_overrides(args.hp), args.randomise),
                  eval_freq=args.eval_freq, n_eval_tasks=args.eval_tasks, checkpoint_freq=args.checkpoint_freq,
                  obs_type=args.obs_type)
    if args.algo in ("shac", "apg"):  # the first-order learners (JAX)
        from .first_order.sweep import sweep
        from .first_order.train import train
    elif compiled:  # PPO, SAC compiled with the env (rejax)
        from .compiled_rl.sweep import sweep
        from .compiled_rl.train import train
    else:
        from .rl.sweep import sweep
        from .rl.train import train
    if args.seeds is not None:
        return sweep(args.algo, args.env, args.timesteps, args.out, args.seeds, executor=args.executor,
                     workers=args.workers, address=args.address, progress=not args.no_progress, **kwargs)
    return train(args.algo, args.env, args.timesteps, args.out, seed=args.seed, progress=not args.no_progress,
                 **kwargs)


def _with_randomise(settings: dict, items) -> dict:
    """``settings`` with the ranges of ``--randomise`` items (NAME=LOW:HIGH) as ``randomise``."""
    if not items:
        return settings
    from logpush_env.randomisation import parse_ranges

    return {**settings, "randomise": parse_ranges(items)}


def _evaluate(args) -> dict:
    """Every stored learner by one path: ``agents.models.evaluate_model`` (its registry's agent)."""
    if args.substeps < 1:
        raise ValueError(f"--substeps must be >= 1, got {args.substeps}")
    if args.substeps != 1 and args.world is not None:
        raise ValueError("--substeps applies to LogPush's suites (the model's contact), not to --world")
    from .models import evaluate_model

    common = dict(iterate=args.iterate, acting=parse_overrides(args.act), out=args.out, progress=not args.no_progress, executor=args.executor,
                  workers=args.workers, address=args.address)
    if args.world is not None:
        return evaluate_model(args.model, world=args.world, episodes=args.episodes, first_seed=args.first_seed,
                              **common)
    return evaluate_model(args.model, suite=args.suite, n_tasks=args.n_tasks, rho=args.rho, substeps=args.substeps,
                          **common)


def add_train(subparsers) -> None:
    """Add ``train`` to an argparse subparsers object (it sets ``func``, which takes the
    Namespace and returns a JSON-able summary)."""
    tr = subparsers.add_parser("train", help="train a learner: SB3 (PPO, SAC; TQC, CrossQ with sb3-contrib), first-order (SHAC, APG) or "
                                             "imitation of demonstrations (BC, diffusion)")
    tr.add_argument("--algo", required=True, choices=TRAIN_ALGOS,
                    help="ppo, sac, tqc or crossq (SB3; the last two need sb3-contrib), shac or apg (first-order, "
                         "through the smoothed step), or bc (behaviour cloning "
                         "of a --dataset), diffusion (diffusion policy of a --dataset), diffusion_pusht (diffusion "
                         "policy of a push-T zarr in Diffusion Policy's layout, acting in plain gym-pusht), or dagger (a student "
                         "of a stored --expert, on the state or on frames), or pose_reader (the block's pose read off "
                         "gym-pusht-style frames by its colour, no training, ahead of a stored --state-policy), or "
                         "keypoint_reader (the same with keypoints learned on drawn frames)")
    tr.add_argument("--backend", default="sb3", choices=("sb3", "rejax"),
                    help="ppo, sac: the library that runs them, sb3 (Stable-Baselines3, torch; the reference) or rejax "
                         "(compiled with the env into one JAX program, the `rl` extra; docs/rl.md)")
    tr.add_argument("--dataset", default=None, help="bc, diffusion: a `logpush demos` output directory or its demos.zarr")
    tr.add_argument("--expert", default=None,
                    help="dagger: the teacher, a stored agent on batched states (e.g. models/pusht_shac/seed_0), or "
                         "ilqr (the batched iLQR MPC on --env's preset) or mppi (state-determined MPPI labels)")
    tr.add_argument("--state-policy", default=None,
                    help="pose_reader, keypoint_reader: the stored policy on pusht_gym's state that acts on the poses read (e.g. "
                         "models/student_pusht_gym_shacselected_random_state)")
    tr.add_argument("--randomise", action="append", default=[], metavar="NAME=LOW:HIGH",
                    help="dagger, shac, apg, --backend rejax: domain randomisation, each copy's parameter NAME (k_a, inertia, com_x, "
                         "com_y, mu; dagger also rho) drawn uniformly in [LOW, HIGH] with every task "
                         "(docs/calibration.md gives the fitted spread), repeatable")
    tr.add_argument("--planner-option", action="append", default=[], metavar="KEY=VALUE",
                    help="dagger --expert ilqr|mppi: a planner option (e.g. w_position=30, replan_every=10; mppi: "
                         "iterations=20, samples=128, temperature=0.1), repeatable")
    add_iterate_option(tr, "dagger: the teacher")
    tr.add_argument("--env", default="logpush_env/PushT-v0", help=f"env id, one of {sorted(ENV_IDS)}")
    tr.add_argument("--rho", type=float, default=None, help="barrier weight to train and evaluate at, N m (preset's)")
    tr.add_argument("--rho-start", type=float, default=None,
                    help="turn on the rho curriculum: start at this rho (N m) and lower it to --rho")
    tr.add_argument("--curriculum-fraction", type=float, default=0.5,
                    help="share of training over which the curriculum lowers rho (default 0.5)")
    tr.add_argument("--timesteps", type=int, default=None, help="the RL learners: env steps, all copies together")
    tr.add_argument("--n-envs", type=int, default=None, help="copies of the env (the preset's)")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--obs-type", default="state",
                    help="observation: state (MlpPolicy), pixels (CnnPolicy) or environment_state_agent_pos "
                         "(MultiInputPolicy); bc: state or pixels (a CNN on the frames); dagger: state, pixels or "
                         "gym_pixels (gym-pusht-style frames)")
    tr.add_argument("--seeds", type=int, nargs="*", default=None,
                    help="a sweep: one run per seed, written to OUT/seed_<k>/ (replaces --seed)")
    tr.add_argument("--out", required=True, help="output directory")
    tr.add_argument("--hp", action="append", default=[], metavar="KEY=VALUE",
                    help="override a hyperparameter (Python literal), repeatable")
    tr.add_argument("--eval-freq", type=int, default=None, help="env steps between evaluations (timesteps/20)")
    tr.add_argument("--eval-tasks", type=int, default=None, help="tasks of the validation suite (64)")
    tr.add_argument("--checkpoint-freq", type=int, default=None, help="env steps between checkpoints (none)")
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_executor_arguments(tr, "a sweep's runs")
    tr.set_defaults(func=_train)


def add_evaluate(subparsers) -> None:
    """Add ``evaluate`` to an argparse subparsers object."""
    ev = subparsers.add_parser("evaluate", help="evaluate a trained model, or every seed of a sweep, on a seeded task suite")
    ev.add_argument("--model", required=True, help="a `logpush train` output directory (a sweep: every seed_<k>/)")
    ev.add_argument("--suite", default=None, help="'<preset>/<split>', split test or validation (model env's test)")
    ev.add_argument("--n-tasks", type=int, default=None, help="first tasks of the suite (all)")
    ev.add_argument("--rho", type=float, default=None, help="barrier weight, N m (the model's training rho)")
    ev.add_argument("--substeps", type=int, default=1,
                    help="contact linearised anew this many times per step (with a small --rho, e.g. 8 and 1e-8: "
                         "the near-hard check of docs/gym_pusht.md)")
    ev.add_argument("--out", default=None, help="output directory (logpush_out/eval/<model dir name>)")
    ev.add_argument("--world", default=None, choices=["gym-pusht"],
                    help="run in an independent world instead of the suite: gym-pusht (pymunk, through the bridge)")
    ev.add_argument("--episodes", type=int, default=100, help="--world: episodes (seeds from --first-seed)")
    ev.add_argument("--first-seed", type=int, default=0, help="--world: the first episode's seed")
    ev.add_argument("--act", action="append", default=[], metavar="KEY=VALUE",
                    help="replace an acting setting of a diffusion policy (execute, inference_steps), repeatable")
    add_iterate_option(ev, "the model (every seed of a sweep)")
    ev.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_executor_arguments(ev, "a sweep's seeds")
    ev.set_defaults(func=_evaluate)
