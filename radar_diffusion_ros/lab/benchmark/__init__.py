"""Per-stage latency, memory and output agreement of the inference path, per model variant.

Every measurement goes through :class:`~radar_diffusion_ros.runtime.enhancer.Enhancer` exactly as
the node calls it (aggregate, rasterise, sample, decode), plus the PointCloud2 message the
node publishes. Variants differ only in the network module handed to the Enhancer and in
``inference.bf16``, so a speed-up measured here is a speed-up of the real path. fp32 eager is
always run: it is the speed and correctness reference. A variant counts as *correct* when its
output BEV agrees with fp32 eager's (same input, same seed) within :class:`Tolerance`; only
correct variants can be called fastest.

Memory (what is measured, per configuration, in one untimed frame after warm-up):

- ``rss_peak_mib``: the process's resident-set high-water mark (``VmHWM``) after resetting it
  through ``/proc/self/clear_refs``; it includes torch's CPU tensors and oneDNN scratch
  (torch allocates CPU memory with malloc/mmap), numpy, and every loaded variant's weights.
  ``rss_increase_mib`` is that peak minus the RSS just before the frame: the working memory of
  one frame. Where the reset is refused, ``rss_peak_mib`` is the never-reset
  ``getrusage(RUSAGE_SELF).ru_maxrss`` and ``rss_peak_reset`` is false.
- ``tracemalloc_peak_mib``: peak of Python + numpy allocations (numpy reports its buffers to
  tracemalloc; torch tensors are not seen), from a second untimed frame.
- on CUDA ``cuda_max_allocated_mib``: ``torch.cuda.max_memory_allocated`` over the frame.

Layout: ``stats`` (variants, stages, tolerance, agreement and summaries: pure; import
them from there), ``eager`` (the eager network of a frozen TorchScript file), ``memory``
(peak-memory probes), ``run`` (the measurement loop), ``report`` (markdown table, JSON) and
``plot`` (the figure); what the machine is comes from ``radar_diffusion_ros.machine``.
"""

from __future__ import annotations

from radar_diffusion_ros.lab.benchmark.plot import write_plot
from radar_diffusion_ros.lab.benchmark.report import format_table, write_json
from radar_diffusion_ros.lab.benchmark.run import (
    enhancer_default_variant,
    run_benchmark,
    synthetic_windows,
)
from radar_diffusion_ros.machine import machine_info
from radar_diffusion_ros.runtime.eager import eager_network_from_script

__all__ = [
    "eager_network_from_script",
    "enhancer_default_variant",
    "format_table",
    "machine_info",
    "run_benchmark",
    "synthetic_windows",
    "write_json",
    "write_plot",
]
