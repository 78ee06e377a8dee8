"""Run a command and write its peak resident set, as ``ru_maxrss``, to a file.

Usage: ``python -I _launcher.py MAXRSS_FILE COMMAND...``; exits with the command's code.

Linux counts in a child's ``ru_maxrss`` the resident set it had before its ``exec``,
which is its parent's: a command started by the benchmark's own (large) process would
report that instead of its own. Started by this small process, its figure is its own
(this one's few MiB being the floor). So this file imports nothing but the standard
library and is run by its path, in isolated mode (``-I``: neither its folder nor the
user's site-packages on ``sys.path``), never as part of the package.
"""

import resource
import subprocess
import sys


def main() -> int:
    code = subprocess.call(sys.argv[2:])
    with open(sys.argv[1], "w") as file:
        file.write(str(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss))
    return code if code >= 0 else 128 - code  # a signal as the shell reports it


if __name__ == "__main__":
    sys.exit(main())
