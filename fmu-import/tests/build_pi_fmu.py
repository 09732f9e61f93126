"""Builds the PI controller FMU of pi_controller.py with pythonfmu into the folder argv[1] and
prints two lines: the FMU's path and the shared libpython its binary needs preloaded (the
importer tests of fmu-import and tests/tests/e2e/fmu.rs use both)."""

import os
import sys
import sysconfig

from pythonfmu.builder import FmuBuilder

script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "pi_controller.py")
print(FmuBuilder.build_FMU(script, dest=sys.argv[1]))
print(os.path.join(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY")))
