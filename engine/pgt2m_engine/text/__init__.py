"""Text side of PG-T2M: splitting prompts into single-verb sub-actions, and the sentence encoder."""
