"""The analyze tests import their helpers (analyze_synth, ulog_writer, analyze_bags) from this folder."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).parent))
