"""The commands baselines/ adds to `contour-gym` (entry-point group contour_gym.commands in
pyproject.toml): reproduce, evaluate, tune-gains, run."""
import argparse
import json

#: what every --help that takes an agent says of agent:PATH and agent-pickle:PATH
AGENT_HELP = ("agent:PATH loads a run folder's safe files (no pickle, so a folder from someone else runs none of "
              "its code); agent-pickle:PATH loads its .zip/.pkl pickles, which can run code when loaded: only for "
              "your own runs (`contour-gym convert-agent RUN` writes an older run's safe files, unpickling it once)")


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .reproduction import reproduce

    reproduce(args.out, quick=args.quick, presets=args.presets, show_progress=not args.no_progress, force=args.force)
    return 0


def register_reproduce(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("reproduce", help="run the paper's experiments and write tables and plots")
    p.add_argument("--quick", action="store_true", help="fewer points per experiment (under a minute)")
    p.add_argument("--out", default="reproduce_out",
                   help="a new output folder (refused if it exists, unless --force)")
    p.add_argument("--force", action="store_true",
                   help="replace --out if it exists and contour-gym wrote it (whole: no stale files stay)")
    p.add_argument("--presets", nargs="+", default=["ideal", "lab", "bench"], choices=["ideal", "lab", "bench"],
                   help="the plant presets to run the experiments on")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_reproduce)


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from contour_gym.output_folder import claimed_out_dir

    from .evaluation import evaluate, print_summary, write_outputs
    from .policies import policy_inputs

    # checked, and locked against a second writer, before the evaluation runs, not after
    with claimed_out_dir(args.out, args.force, "evaluate", inputs=policy_inputs(args.policy)):
        rows, traces = evaluate(args.policy, suite=args.suite, plant=args.plant, seeds=args.seeds,
                                record=not args.no_plots, show_progress=not args.no_progress,
                                stop_time=args.stop_time)
        print_summary(rows)
        write_outputs(args.out, rows, traces)
    print(f"wrote {args.out}/evaluate.json, evaluate.csv" + ("" if args.no_plots else " and PNG plots"))
    return 0


def register_evaluate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evaluate", help="run policies over a suite of contours and seeds")
    p.add_argument("--policy", nargs="+", default=["reference"],
                   help="reference, random, ismc, vg-ccc, tuned, tuned:PATH, family-tuned:FAMILY, agent:PATH, agent-pickle:PATH, pretrained "
                        "or frozen:PATH (several allowed). " + AGENT_HELP + "; frozen:PATH is agent:PATH frozen after "
                        "each run's first decision (it repeats that action to the run's end: the ablation that says "
                        "what moving the gains is worth)")
    p.add_argument("--suite", default="test", help="test (held out; heldout is another name for it), validation "
                   "(the suite that chooses models), toolpath (the held-out G-code programs), paper, robustness "
                   "(the test cases unloaded, under a 1 V load step at 1 s and with friction x1.5 from 1 s), "
                   "all (paper and test), validation-2 (the old test suite, a second validation suite), or a "
                   "family's suite, FAMILY-val (machining, disturbances, unknown-plant, disturbances-v1) and, for the "
                   "final report only (docs/protocol.md), FAMILY-test")
    p.add_argument("--stop-time", type=float, default=0.0,
                   help="s: end each run with a stop (the feed decelerating to rest over this time, then 0.25 s "
                        "at rest), scored by its overshoot and settling time; 0 (default) ends at full feed")
    p.add_argument("--plant", default="bench",
                   help="bench (the calibrated bench preset), lab or ideal")
    p.add_argument("--seeds", type=int, default=3, help="evaluation seeds per case (0 .. seeds - 1)")
    p.add_argument("--out", default="evaluate_out", help="a new folder (refused if it exists, unless --force)")
    p.add_argument("--force", action="store_true",
                   help="replace --out if it exists and contour-gym wrote it (whole: no stale files stay)")
    p.add_argument("--no-plots", action="store_true", help="write the tables only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_evaluate)


def _cmd_tune(args: argparse.Namespace) -> int:
    from .tune import tune

    if args.suite != "train":
        raise ValueError(f"suite = {args.suite!r}: the tuner searches on the training scenarios ('train') only")
    from .tune_storage import url_password, scrub

    try:
        result = tune(args.trials, storage=args.storage, study_name=args.study, out_dir=args.out,
                      n_scenarios=args.scenarios, seed=args.seed, show_progress=not args.no_progress,
                      plant=args.plant, family=args.family)
    except Exception as exc:  # a storage password is never printed, whatever raised (a traceback included)
        import traceback

        if url_password(args.storage) and url_password(args.storage) in "".join(traceback.format_exception(exc)):
            raise ValueError(scrub(f"{type(exc).__name__}: {exc}", args.storage)) from None
        raise
    print(json.dumps(result, indent=1))
    return 0


def register_tune_gains(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("tune-gains", help="search constant gains with Optuna on the training scenarios")
    p.add_argument("--suite", default="train", help="the scenarios searched on: train (the training draws) only")
    p.add_argument("--trials", type=int, default=50, help="more trials to run (a study of the same name resumes); 0 reads the study's best back "
                   "into --out/tuned_gains.json (tuned_gains_STUDY.json for another --study) without running any")
    p.add_argument("--storage", default=None, help="an Optuna storage URL, e.g. postgresql://user@host/db for workers on several "
                   "machines (default: the journal file tune.journal in --out, safe for several processes here)")
    p.add_argument("--study", default="contour-gym-fixed-gains",
                   help="the Optuna study's name (letters, digits, . _ -; up to 100); its result is --out/tuned_gains.json "
                        "for the default name, --out/tuned_gains_STUDY.json for any other")
    p.add_argument("--scenarios", type=int, default=16, help="fixed training draws each trial simulates, 1 to 1000 "
                   "(a study records it with --plant: workers and readers of the study must give the same)")
    p.add_argument("--plant", default="bench",
                   help="the training scenarios' plant: bench (default), lab, ideal, or randomized "
                        "(Randomized-v1's own plant draws around the bench preset)")
    p.add_argument("--family", default=None,
                   help="tune on a scenario family's training draws instead (machining, disturbances, unknown-plant, "
                        "disturbances-v1; "
                        "docs/protocol.md), recorded in the study; its plants are drawn around the bench")
    p.add_argument("--seed", type=int, default=0, help="the sampler's seed (mixed with the host and process id, so workers differ)")
    p.add_argument("--out", default="tune_out", help="folder of the study's result tuned_gains[_STUDY].json (and of the default journal study, tune.journal)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_tune)


def _cmd_run(args: argparse.Namespace) -> int:
    from .program_run import metrics_table, run_program

    result = run_program(args.program, args.out, policy=args.policy, plant=args.plant, pass_index=args.pass_index,
                         blend_tolerance=args.blend_tolerance, feedrate_override=args.feedrate_override,
                         seed=args.seed, force=args.force, command=args.command_line, log_every=args.log_every,
                         cutting_load=args.cutting_load)
    print(f"{args.program} pass {args.pass_index} under {args.policy} on the {args.plant} plant:")
    print(metrics_table(result["metrics"], result["feed_profile"]))
    if "cutting_load" in result:
        cut = result["cutting_load"]
        print(f"  {'cutting load (' + cut['material'] + '): force / level x, y':<52s} {cut['force_n']:.4g} N / "
              f"{cut['level_v'][0]:.3g}, {cut['level_v'][1]:.3g} V, engaged {100 * result['engaged_share']:.3g} % "
              f"of the run")
    for note in result["notes"]:
        print(f"  note: {note}")
    print(f"wrote {args.out}/run.json, trajectory.csv, path_error.png and error_and_feed.png")
    return 0


def register_run(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="simulate a G-code program (one cutting pass) under a policy")
    p.add_argument("program", help="a G-code file (G0-G3, G17, G20/G21, G90/G91, F)")
    p.add_argument("--policy", default="reference",
                   help="reference, tuned, pretrained, agent:PATH, agent-pickle:PATH, tuned:PATH, vg-ccc or ismc. "
                        + AGENT_HELP)
    p.add_argument("--plant", default="bench", help="bench (default), lab or ideal")
    p.add_argument("--out", required=True, help="a new folder for run.json, trajectory.csv and the plots")
    p.add_argument("--force", action="store_true", help="replace --out if it exists and contour-gym wrote it")
    p.add_argument("--pass-index", type=int, default=0, help="which cutting pass (rapid moves separate passes)")
    p.add_argument("--blend-tolerance", type=float, default=0.01, help="corner blending tolerance (mm; 0 = stop)")
    p.add_argument("--feedrate-override", type=float, default=1.0, help="scale of the programmed F")
    p.add_argument("--seed", type=int, default=0, help="the position noise's seed")
    p.add_argument("--log-every", type=int, default=10, help="samples per trajectory row (10: 1 kHz; 1: 10 kHz)")
    p.add_argument("--cutting-load", metavar="MATERIAL", default=None,
                   help="a cutting force while the tool cuts (aluminium, brass, mild steel, stainless steel, "
                        "wood/mdf, plastic; the default cut of contour_gym.sim.cutting): run.json gets the load "
                        "and the engaged share")
    p.set_defaults(func=_cmd_run)
