"""Pictures of poses and clips without Blender: ``raster`` (numpy only: the add-on's thumbnails,
where Blender's background mode cannot render offscreen), and for the command line ``png``
(PNG/GIF files), ``text``, ``preview``, ``sheet`` (through Pillow) and ``plot`` (matplotlib).

Nothing is imported here, so that the add-on's ``render.raster`` never pulls in Pillow.
"""
