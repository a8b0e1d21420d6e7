"""python -m lrt_cl.cli"""
import sys

from lrt_cl.cli.main import main

sys.exit(main())
