"""The training corpus built from ../shared/data (or a user's HumanML3D)."""
