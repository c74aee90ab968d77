"""The motion core: rotations, the SMPL-22 skeleton, kinematics and IK, the clip format
and the operations on clips, the model's features, and floor/seat support.
"""
