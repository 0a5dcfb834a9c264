"""`radar-diffusion train`: train a model from a YAML config (resumable, DDP under torchrun)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train",
        help="train a model (diffusion or radarhd baseline) from a config file",
        description="Train from a YAML config. Under torchrun it trains data-parallel "
        "(gloo on CPU, nccl on GPU). Checkpoints go to train.out_dir/last.pt.",
    )
    p.add_argument("--config", required=True, help="YAML config (see config/train_*.yaml)")
    p.add_argument("--resume", action="store_true", help="continue from out_dir/last.pt")
    p.add_argument(
        "--stop-after",
        type=int,
        default=None,
        metavar="N",
        help="stop this call after N more iterations (with a checkpoint); the run's target "
        "train.iterations is unchanged, so a later --resume carries on",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key, e.g. --set train.iterations=500 (YAML value syntax)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def parse_overrides(items: list[str]) -> dict[str, object]:
    import yaml

    from radar_diffusion_ros.errors import ConfigError

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set expects KEY=VALUE, got {item!r}")
        out[key.strip()] = yaml.safe_load(value)
    return out


def run(args: argparse.Namespace) -> int:
    from radar_diffusion_ros.config_file import load_config
    from radar_diffusion_ros.lab.training.train import train

    cfg = load_config(args.config, overrides=parse_overrides(args.set))
    result = train(
        cfg, resume=args.resume, progress=not args.no_progress, stop_after=args.stop_after
    )
    print(f"step {result.step}: checkpoint {result.last_checkpoint}, log {result.log_path}")
    if result.val:
        print("validation: " + ", ".join(f"{k}={v:.4g}" for k, v in result.val.items()))
    return 0
