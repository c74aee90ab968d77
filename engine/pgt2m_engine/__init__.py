"""PG-T2M engine: text -> sub-actions -> guide poses -> motion diffusion -> SMPL-22 clip.

Never imports ``bpy``; the Blender add-on (``pgt2m_blender``) calls into it.
"""

__version__ = "0.1.0"
