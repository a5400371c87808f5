"""SocBots tools: the ``socbots`` command line, the launcher, experiment drivers, reports, bags, render, benchmarks.

This package may import every other SocBots package; none of them imports it (tests/test_layering.py).
"""
