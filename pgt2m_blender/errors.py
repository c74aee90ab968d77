"""The add-on's error for input a bake cannot use."""


class BakeError(ValueError):
    """Input the bake cannot use; the message is one line for an operator report."""
