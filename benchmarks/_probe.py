"""What the probe scripts here share: their dataset and model options, and the Enhancer and
scoring config they build from them (``import _probe``: the scripts run from this folder)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any


def probe_parser(doc: str, dataset: bool = True) -> argparse.ArgumentParser:
    """A parser with the options every probe takes: ``dataset`` (one folder; False: the
    script adds its own), ``--model``, ``--frames``, ``--history``, ``--every``, ``--threads``."""
    p = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    if dataset:
        p.add_argument("dataset", help="a VoD-layout or Astyx folder with LiDAR")
        p.add_argument("--frames", default=None, metavar="A:B", help="frame numbers A..B-1")
    p.add_argument("--model", default=None, help="exported model (default: the shipped one)")
    p.add_argument("--history", type=int, default=5, help="radar frames per sample (at most)")
    p.add_argument("--every", type=int, default=1, help="every k-th frame")
    p.add_argument("--threads", type=int, default=2, help="torch threads")
    return p


def load_probe(args: argparse.Namespace) -> tuple[Any, Any]:
    """``(enhancer, cfg)``: the model of ``args.model`` on its fastest correct backend, and
    the config that scores every row (its window, ``args.history`` frames)."""
    import torch

    from radar_diffusion_ros.lab.evaluation import reference_config
    from radar_diffusion_ros.lab.training.pairs import with_history
    from radar_diffusion_ros.runtime.enhancer import Enhancer

    torch.set_num_threads(args.threads)
    enh = Enhancer.from_file(args.model)
    return enh, with_history(reference_config(args.model), args.history, "--history")


def per_frame(fn: Callable[[Any], Any]) -> Callable[[Any], Any]:
    """``fn(sample)`` computed once per frame: ``evaluate_dataset`` calls every row of a
    frame in turn, so the rows that decode one network output share it (the newest kept)."""
    last: dict[str, Any] = {}

    def once(sample: Any) -> Any:
        if last.get("id") != sample.frame_id:
            last.update(id=sample.frame_id, value=fn(sample))
        return last["value"]

    return once
