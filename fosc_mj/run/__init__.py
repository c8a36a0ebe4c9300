"""Runs: one scenario under one controller (`single`), and several controllers side by side on one
scenario (`compare`).
"""
