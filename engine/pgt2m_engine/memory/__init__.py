"""The pose memory (paper section 3.3-3.4): sub-sentence clusters -> guide poses."""
