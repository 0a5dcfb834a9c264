"""How well a confidence table fitted on one validation set transfers to others.

For a model with an occupancy output, each set's points (decoded at ``--p``, with their raw
occupancy and whether a LiDAR return lies within ``inference.confidence_radius``) are
gathered as ``radar-diffusion evaluate`` gathers them. A table is then fitted on the first
set. For every set the script prints the expected calibration error (10 bins) twice: once
through the model's own table and once through the new one.

    python benchmarks/calibration_transfer.py data/sim5/val_high data/sim5/check2_high \
        data/astyx/dataset_astyx_hires2019#300:400 --every 2 --history 5
"""

from __future__ import annotations

from _probe import load_probe, probe_parser

from radar_diffusion_ros.core.confidence import (
    calibrate,
    calibration_error,
    fit_calibration,
    reliability,
)
from radar_diffusion_ros.datasets import open_dataset
from radar_diffusion_ros.lab.evaluation import (
    ConfidenceRecorder,
    evaluate_dataset,
    model_methods,
)


def main() -> None:
    p = probe_parser(__doc__, dataset=False)
    p.add_argument(
        "datasets", nargs="+", help="folders, FOLDER#A:B for frames A..B-1; fit on the first"
    )
    p.add_argument("--p", type=float, default=0.05, help="occupancy threshold of the points")
    args = p.parse_args()
    enh, cfg = load_probe(args)
    inference = enh.config.inference
    gathered = {}
    for spec in args.datasets:
        path, _, frames = spec.partition("#")
        methods = model_methods(enh, "model", None, None, [args.p])
        recorder = ConfidenceRecorder(dict.fromkeys(methods, inference))
        ds = open_dataset(path, frames=frames or None)
        evaluate_dataset(ds, cfg, methods, every=args.every, observe=recorder)
        raw, hit, _ = recorder.samples(next(iter(methods)))
        gathered[spec] = (raw, hit)
    table = fit_calibration(*gathered[args.datasets[0]]).table
    print(f"table fitted on {args.datasets[0]} (points at p >= {args.p:g}); ECE, 10 bins:")
    for spec, (raw, hit) in gathered.items():
        own = calibration_error(reliability(calibrate(raw, inference.confidence_calibration), hit))
        new = calibration_error(reliability(calibrate(raw, table), hit))
        print(f"{spec}: {raw.size} points, the model's table {own:.3f}, the new table {new:.3f}")


if __name__ == "__main__":
    main()
