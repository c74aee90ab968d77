"""Rig mapping and import: reading BVH, mapping a rig's joints onto SMPL-22 (shipped maps,
the automatic mapper), retargeting to SMPL, HumanML3D files, and export bone names.
"""
