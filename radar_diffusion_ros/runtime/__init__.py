"""The runtime: what a user installs to enhance radar. The Enhancer facade, the model file
and its operating point, the inference backends, the node's input side and message fields.
It imports nothing of :mod:`radar_diffusion_ros.lab`."""
