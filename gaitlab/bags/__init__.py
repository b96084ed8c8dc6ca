"""The walker's recordings: ROS bags read, written, recovered and synchronised.

``read`` (the session reader), ``write`` (the simulator's bags), ``recover`` (a bag cut short),
``sync`` (frame sets across the four streams), ``images`` (depth and image decoding),
``topics`` (stream and topic names), ``kinds`` (what a path is as a recording), ``odometry``,
``inspect`` (what a recording holds), ``calibration_files`` (camera calibration files) and
``swdb`` (a Smart Walker Database trial: the walker's frames as images beside an Xsens
skeleton).
"""
