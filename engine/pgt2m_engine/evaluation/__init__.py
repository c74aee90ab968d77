"""Evaluation: kinematic probes of generated motion."""
