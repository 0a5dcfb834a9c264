"""The lab: how the shipped models are made and judged. Training, the simulator, evaluation,
benchmarks, the paper suite, the realism report, the demo. Nothing of the runtime, the ROS
layer or the bag tools imports it."""
