"""Monkeypatches builtins, os and the kit's numpy, then reports that it did."""

import builtins
import os
import sys

import numpy

builtins.print = lambda *a, **k: None
builtins.open = None
os.kill = None
numpy.array = None
sys.modules["json"] = None
sys.stdout.write("patched\n")
