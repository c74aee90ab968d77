"""Generation control: what the sampling loop imposes (keyed poses, root paths, loops) and
the timeline of sub-actions and the frames each owns.
"""
