"""Rendering scenes: frames (plain, smoothed, supersampled), ground truth, images, errors.

Sits on top of shd_lang and shd_backend_c; the CLI and the tuner use it.
"""
