"""`radar-diffusion evaluate`: raw radar vs enhanced clouds against ground-removed LiDAR."""

from __future__ import annotations

import argparse

from radar_diffusion_ros.commands._bag_args import add_strict_argument
from radar_diffusion_ros.topics import ENHANCED_TOPIC as DEFAULT_ENHANCED_TOPIC


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "evaluate",
        help="CD/MHD/UCD/UMHD (2D, 3D) of raw radar and enhanced clouds on a VoD-layout folder "
        "or a rosbag2",
        description="Reference: LiDAR with ground removed, in the radar frame, cropped to the "
        "FOV and BEV box. Compares raw num_frames radar with a model run here at one or more "
        "step counts (--model/--steps) and/or with an `enhance` output folder (--enhanced). "
        "With --bag instead of --dataset: the radar frames the node would enhance, their "
        "history as the node's frame buffer builds it, the LiDAR scan of the same stamp moved "
        "into the radar frame with /tf_static, and the clouds of --enhanced-topic (e.g. from "
        "`enhance-bag` or a recording of the node) matched by stamp; frames without an "
        "enhanced cloud are left out; the model runs here only with --model or --steps. "
        "Writes per_frame.csv, summary.md (the means, and each model against raw radar, the "
        "classical rows and the first model frame by frame: frames won, the mean paired "
        "difference and its 95 % bootstrap interval), cdf_2d.png, tradeoff_2d.png (every "
        "method's mean UCD against CD, each model's sweep as a line) and topdown.png into --out; "
        "for each model with an occupancy output also reliability_<label>.csv, reliability.png and "
        "confidence_calibration_<label>.json (the raw occupancy of its points against "
        "LiDAR within inference.confidence_radius, for export --confidence-calibration).",
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument(
        "--dataset", help="View-of-Delft-layout or Astyx HiRes2019 folder with LiDAR (detected)"
    )
    src.add_argument("--bag", help="rosbag2 with radar, LiDAR, odometry and /tf_static")
    p.add_argument(
        "--model",
        nargs="+",
        default=None,
        help="exported model(s) (default: the shipped one); the first one's BEV window is the "
        "reference of every row",
    )
    p.add_argument("--steps", type=int, nargs="*", default=None, help="step counts to evaluate")
    p.add_argument(
        "--thresholds",
        type=float,
        nargs="*",
        default=None,
        help="output grey thresholds to evaluate (default: the model's); tune on validation data",
    )
    p.add_argument(
        "--occupancy-thresholds",
        type=float,
        nargs="*",
        default=None,
        help="occupancy probabilities to evaluate, for models with an occupancy output "
        "(default: the model's); tune on validation data",
    )
    p.add_argument(
        "--threshold-scales",
        type=float,
        nargs="*",
        default=None,
        metavar="S",
        help="the model's own occupancy threshold at each frame's mount and history times "
        "each factor S: two models side by side at equal point counts (not with "
        "--occupancy-thresholds)",
    )
    p.add_argument(
        "--far-factors",
        type=float,
        nargs="*",
        default=None,
        help="far-range threshold factors to evaluate, one at every mount "
        "(inference.occupancy_far_factor_by_mount, models with an occupancy output; "
        "default: the model's); tune on validation data",
    )
    p.add_argument(
        "--keep-radar-far-mins",
        type=float,
        nargs="*",
        default=None,
        help="radar floors to evaluate (inference.keep_radar_far_min, for models with "
        "keep_radar; default: the model's); tune on validation data",
    )
    p.add_argument(
        "--far-ranges",
        nargs="*",
        default=None,
        metavar="START:END",
        help="far ramps to evaluate, metres from the radar (inference.occupancy_far_range; "
        "default: the model's); tune on validation data",
    )
    p.add_argument(
        "--evidence-radii",
        type=float,
        nargs="*",
        default=None,
        metavar="M",
        help="evidence radii to evaluate, metres (inference.evidence_radius, models with an "
        "occupancy output; 0: off; default: the model's)",
    )
    p.add_argument(
        "--keep-radar-radii",
        type=float,
        nargs="*",
        default=None,
        metavar="M",
        help="keep radii to evaluate, metres (inference.keep_radar_radius: every pixel that "
        "near an occupied radar pixel published beside the cut; above 0 with keep_radar on; "
        "default: the model's)",
    )
    p.add_argument("--enhanced", default=None, help="folder of NNNNN.bin from `enhance`")
    p.add_argument("--no-model", action="store_true", help="only raw radar (and --enhanced)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--split", default=None, help="ImageSets split (View-of-Delft layout)")
    p.add_argument(
        "--frames", default=None, metavar="A:B", help="frame numbers A..B-1 of --dataset"
    )
    p.add_argument(
        "--radar-height",
        type=float,
        default=None,
        help="radar height above the ground in m (default: the dataset's calibration or "
        "mount; with --bag: the model's, as the node's radar_height 0)",
    )
    p.add_argument(
        "--no-classical", action="store_true", help="leave out the classical rows (dilation...)"
    )
    p.add_argument(
        "--history",
        type=int,
        default=None,
        metavar="N",
        help="radar frames per sample with --dataset, 1 to the model's num_frames (default: "
        "num_frames): 1 scores single snapshots, as a node sees them at start-up",
    )
    drives = "an Astyx --dataset as real drives (`radar-diffusion drives`): node histories"
    p.add_argument("--drives", action="store_true", help=drives + "; a table per buffer fill")
    alone = "also each model on its newest frame alone"
    p.add_argument("--newest-alone", action="store_true", help=alone)
    p.add_argument(
        "--without-attributes",
        action="store_true",
        help="with --dataset: feed x, y, z only, as a radar driver without RCS and Doppler "
        "fields would (for models with rcs / doppler inputs)",
    )
    p.add_argument("--limit", type=int, default=None, help="at most N frames")
    p.add_argument("--every", type=int, default=1, help="use every k-th frame")
    p.add_argument("--threads", type=int, default=None, help="torch threads")
    p.add_argument("--out", default="eval_output", help="output folder")
    p.add_argument(
        "--figures",
        type=int,
        default=4,
        metavar="N",
        help="frames spread over the run drawn top down into topdown.png, every row's points "
        "coloured by their distance to the LiDAR (default 4; 0: none)",
    )
    suite = p.add_argument_group(
        "--suite paper",
        "the paper's experiments on --dataset: Table I (2D, with the baseline), Table II "
        "(GICP registration of pairs > 1 m apart), Table III (3D ablation over --ablation "
        "models) and the sampling-steps frontier, into OUT/results.md and OUT/frontier.png",
    )
    suite.add_argument("--suite", choices=["paper"], default=None)
    suite.add_argument(
        "--baseline", default=None, help="RadarHD baseline model (default: the shipped one)"
    )
    suite.add_argument(
        "--ablation",
        action="append",
        default=[],
        metavar="LABEL=MODEL",
        help="an extra model for Table III (repeatable)",
    )
    suite.add_argument("--frontier-steps", type=int, nargs="+", default=[1, 2, 5, 10, 25, 50, 100])
    suite.add_argument("--fid-weights", default=None, help="pt_inception weights for FID_BEV")
    bag = p.add_argument_group("with --bag")
    bag.add_argument("--radar-topic", default="/radar/points")
    bag.add_argument(
        "--enhanced-topic",
        default=None,
        help=f"enhanced PointCloud2 topic (default {DEFAULT_ENHANCED_TOPIC}, used if present; "
        "'' for none)",
    )
    bag.add_argument("--lidar-topic", default="/lidar/points")
    add_strict_argument(bag)
    bag.add_argument("--odom-topic", default="/odom", help="'' for none (static radar)")
    bag.add_argument(
        "--lidar-tolerance", type=float, default=0.05, help="s between LiDAR and radar stamps"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    import numpy as np
    import torch

    from radar_diffusion_ros.commands._model_args import colon_rows
    from radar_diffusion_ros.datasets import open_dataset
    from radar_diffusion_ros.datasets.vod import load_lidar_bin
    from radar_diffusion_ros.errors import InputError
    from radar_diffusion_ros.io_utils import atomic_write_text
    from radar_diffusion_ros.lab.evaluation import (
        CLASSICAL,
        ConfidenceRecorder,
        classical_methods,
        evaluate_dataset,
        frames_to_score,
        model_methods,
        newest_alone,
        reference_config,
        summary_table,
        write_cdf_plot,
        write_csv,
        write_reliability,
        write_tradeoff_plot,
    )
    from radar_diffusion_ros.lab.per_frame import (
        TopDownRecorder,
        comparison_pairs,
        fill_table,
        paired_table,
    )
    from radar_diffusion_ros.lab.training.pairs import with_history
    from radar_diffusion_ros.runtime.enhancer import Enhancer

    if args.suite:
        return _run_suite(args)
    if args.bag and (
        args.enhanced or args.split or args.frames or args.history or args.without_attributes
    ):
        raise InputError(
            "--enhanced, --split, --frames, --history and --without-attributes are for "
            "--dataset; a bag uses "
            "--enhanced-topic and the node's frame buffer"
        )
    if args.figures < 0:
        raise InputError(f"--figures must be 0 or more, got {args.figures}")
    if args.threads:
        torch.set_num_threads(args.threads)
    methods = {} if args.no_classical else classical_methods()
    paths = args.model or [None]
    run_model = not args.no_model and (
        args.dataset is not None or args.model is not None or args.steps is not None
    )
    cfg = reference_config(paths[0])
    if args.history is not None:
        cfg = with_history(cfg, args.history, "--history")
    with_confidence = {}  # method label -> its model's inference config
    far_ranges = None  # (start, end) pairs; the swept config checks 0 <= start < end
    if args.far_ranges:
        rows = colon_rows(args.far_ranges, "--far-ranges", "START:END (metres)", 2, sort=False)
        far_ranges = [(start, end) for start, end in rows]
    if run_model:
        for path in paths:
            enh = Enhancer.from_file(path, seed=args.seed)
            name = "model" if len(paths) == 1 else f"model {Path(str(path)).stem}"
            these = model_methods(
                enh,
                name,
                args.steps,
                args.thresholds,
                args.occupancy_thresholds,
                args.far_factors,
                args.keep_radar_far_mins,
                far_ranges,
                args.threshold_scales,
                args.evidence_radii,
                args.keep_radar_radii,
            )
            if args.newest_alone:
                these.update(newest_alone(these))
            methods.update(these)
            if enh.config.model.has_occupancy:
                with_confidence.update(dict.fromkeys(these, enh.config.inference))
    recorder = ConfidenceRecorder(with_confidence)
    empty = np.zeros((0, 4), np.float32)
    if args.enhanced:
        folder = Path(args.enhanced)

        def read_enhanced(s):
            path = folder / f"{s.frame_id}.bin"
            return load_lidar_bin(path) if path.is_file() else empty

        methods["enhanced (folder)"] = read_enhanced

    if args.bag:
        from radar_diffusion_ros.commands._bag_args import input_bag
        from radar_diffusion_ros.lab.bag_evaluation import evaluate_bag

        topdown = TopDownRecorder(args.figures)  # a bag's frame count is known at the end
        with input_bag(args) as bag:
            rows, notes = evaluate_bag(
                bag,
                cfg,
                methods,
                radar_topic=args.radar_topic,
                lidar_topic=args.lidar_topic,
                odom_topic=args.odom_topic or None,
                enhanced_topic=args.enhanced_topic,
                lidar_tolerance=args.lidar_tolerance,
                radar_height=args.radar_height,
                limit=args.limit,
                every=args.every,
                observe=_observers(recorder, topdown),
            )
        for note in notes:
            print(note, file=sys.stderr)
        source = args.bag
    else:
        ds = open_dataset(
            args.dataset,
            frames=args.frames,
            split=args.split,
            radar_height=args.radar_height,
            drives=args.drives,
            num_frames=cfg.bev.num_frames,
        )
        total = len(frames_to_score(len(ds), args.every, args.limit))
        topdown = TopDownRecorder(args.figures, total)
        rows = evaluate_dataset(
            ds,
            cfg,
            methods,
            limit=args.limit,
            every=args.every,
            observe=_observers(recorder, topdown),
            attributes=not args.without_attributes,
        )
        source = args.dataset + (f" frames {args.frames}" if args.frames else "")
        source += f", {cfg.bev.num_frames}-frame radar history"
        source += " (real drives: the node's buffer rules)" if args.drives else ""
        if args.without_attributes:
            source += ", x, y, z only (no RCS or Doppler)"
    out = Path(args.out)
    write_csv(rows, out / "per_frame.csv")
    table = summary_table(rows)
    text = f"# Evaluation of {source}\n\nMeans over frames; distances in metres.\n\n{table}\n"
    by_fill = fill_table(rows) if args.drives else ""
    text += f"\n## By buffer fill (2D CD / UCD)\n\n{by_fill}\n" if by_fill else ""
    methods_run = list(dict.fromkeys(r["method"] for r in rows))
    pairs = comparison_pairs(methods_run, ["radar", *CLASSICAL])
    if pairs:
        text += (
            "\n## Frame by frame\n\nEach model row (A) against raw radar, the classical rows "
            "and the first model row (B), on the frames both scored: the frames A won, the "
            "mean of A - B per frame (negative: A better) and its 95 % bootstrap interval "
            "over the frames (below about 10 frames it understates the uncertainty: read the "
            "frames won).\n\n" + paired_table(rows, pairs) + "\n"
        )
    atomic_write_text(out / "summary.md", text)
    written = ["per_frame.csv", "summary.md", write_cdf_plot(rows, out / "cdf_2d.png").name]
    written.append(write_tradeoff_plot(rows, out / "tradeoff_2d.png").name)
    picture = topdown.write(out / "topdown.png", cfg.bev.x_range, cfg.bev.y_range)
    if picture is not None:
        written.append(picture.name)
    written += [p.name for p in write_reliability(recorder, out, frames={r["frame"] for r in rows})]
    print(table)
    if by_fill:
        print(by_fill)
    print(f"wrote {out}/" + ", ".join(written))
    return 0


def _observers(*observers):
    """One ``observe`` hook of ``evaluate_dataset`` that hands each scored cloud to all."""

    def observe(*scored):
        for o in observers:
            o(*scored)

    return observe


def _run_suite(args: argparse.Namespace) -> int:
    import shlex

    import torch

    from radar_diffusion_ros.datasets import open_dataset
    from radar_diffusion_ros.errors import InputError
    from radar_diffusion_ros.lab.paper_suite import run_paper_suite, write_results
    from radar_diffusion_ros.runtime.enhancer import (
        BASELINE_MODEL_NAME,
        Enhancer,
        default_model_path,
    )

    if not args.dataset:
        raise InputError("--suite paper runs on a dataset folder: give --dataset")
    if args.threads:
        torch.set_num_threads(args.threads)
    if args.model and len(args.model) > 1:
        raise InputError("--suite paper takes one --model (ours); add others with --ablation")
    model_path = args.model[0] if args.model else None
    ours = Enhancer.from_file(model_path, seed=args.seed)
    if args.steps:
        ours.steps = args.steps[0]
    base_path = args.baseline or default_model_path(BASELINE_MODEL_NAME)
    baseline = Enhancer.from_file(base_path, seed=args.seed)
    models = {
        "ours": _shown(model_path or default_model_path()),
        "RadarHD baseline": _shown(base_path),
    }
    ablations = {}
    for item in args.ablation:
        label, sep, path = item.rpartition("=")  # labels may hold "=", paths rarely
        if not sep or not label or not path:
            raise InputError(f"--ablation expects LABEL=MODEL, got {item!r}")
        ablations[label] = Enhancer.from_file(path, seed=args.seed)
        models[label] = path
    ds = open_dataset(
        args.dataset, frames=args.frames, split=args.split, radar_height=args.radar_height
    )
    result = run_paper_suite(
        ds,
        ours,
        baseline,
        ablations,
        steps=args.frontier_steps,
        every=args.every,
        limit=args.limit,
        fid_weights=args.fid_weights,
    )
    command = "radar-diffusion " + " ".join(shlex.quote(a) for a in args.argv)
    path = write_results(result, args.out, args.dataset, command, models)
    for table in (result.table1, result.table2, result.table3, result.frontier):
        print(table + "\n")
    print(f"wrote {path} and {path.parent / 'frontier.png'}")
    return 0


def _shown(path: object) -> str:
    """A path as a report shows it: relative to the working directory when inside it."""
    from pathlib import Path

    p = Path(str(path)).resolve()
    try:
        return str(p.relative_to(Path.cwd()))
    except ValueError:
        return str(p)
