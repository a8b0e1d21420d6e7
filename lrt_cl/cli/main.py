"""The command line: lrt-cl devices | reference | run | sweep | plot | bench | plan | demo.

Every user error prints one line `lrt-cl: error: ...` and exits with code 2; an
internal error (a bug, a driver failure) prints a short message naming a file that
holds its traceback and exits with code 3.  Outputs are checked for writability
before any computation starts.

Each command is a module of this package with a `main(args)`, imported by name when it runs
(COMMANDS): `lrt-cl devices` does not load matplotlib."""
from __future__ import annotations

import importlib
import os
import sys
import tempfile
import time
import traceback

from lrt_cl.cli.parser import build_parser
from lrt_cl.core.errors import DeviceError, UsageError

#: the command modules of lrt_cl.cli, by command (each has main(args))
COMMANDS = ("devices", "reference", "run", "sweep", "plot", "bench", "plan", "demo")


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    try:
        rc = importlib.import_module(f"{__package__}.{a.command}").main(a)
    except UsageError as e:      # the user's input (a device choice included)
        print(f"lrt-cl: error: {e}", file=sys.stderr)
        return 2
    except DeviceError as e:     # no device, a driver or compiler failure: not the user's input
        print(f"lrt-cl: device failure: {e}", file=sys.stderr)
        return 3
    except OSError as e:         # a path of the user's that cannot be read or written
        print(f"lrt-cl: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lrt-cl: interrupted", file=sys.stderr)
        return 130
    except Exception as e:       # a bug, or a driver failure: not the user's input
        path = _write_traceback(argv)
        print(f"lrt-cl: internal error: {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}\n"
              f"lrt-cl: the traceback is in {path}; please report it", file=sys.stderr)
        return 3
    return rc or 0


def _write_traceback(argv) -> str:
    fd, path = tempfile.mkstemp(prefix=time.strftime("lrt-cl-error-%Y%m%d-%H%M%S-"), suffix=".txt")
    with os.fdopen(fd, "w") as f:
        f.write("lrt-cl " + " ".join(sys.argv[1:] if argv is None else argv) + "\n\n")
        traceback.print_exc(file=f)
    return path


if __name__ == "__main__":
    sys.exit(main())
