"""Monocular completion networks (MCN): image + sparse disparities -> dense disparities.

Each network is a registered ``completion`` component, one module each; the Lightning module
that trains one on proxies lives beside them.
"""
