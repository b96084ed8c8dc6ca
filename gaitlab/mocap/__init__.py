"""A gait lab's motion-capture files: C3D, TRC and BVH, marker sets, users' mappings.

Read and written here; the joint centres built from the markers, and a file's motion as
gaitlab's keypoints, are the gait engine's (:mod:`gaitlab.gait.joint_centres`,
:mod:`gaitlab.gait.motion`).
"""
