"""ROS 2 layer: everything that imports rclpy lives here.

``node`` (the ``radar_enhancer`` node) and its ``parameters``; ``play``/``record`` (a bag
into and out of the live graph); ``live`` (the node as a child process with a bag played
into it); ``messages``/``pointcloud2`` (message conversions, import-light: no torch, so
``radar_diffusion_ros.ros.pointcloud2`` can be used on its own and by the offline bag tools).
"""
