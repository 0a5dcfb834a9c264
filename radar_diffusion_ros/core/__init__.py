"""Pure algorithm core: numpy/scipy/torch only, no ROS and no file formats."""
