"""Command-line interface: ``hazardmap run|validate|synth|compare|template|model``.

argparse and printing only; the work is done by the services below the CLI. Importing this
package (and ``hazardmap --help``) stays light: heavy imports happen inside the commands.
"""

from hazardmap.cli.main import build_parser, console_main, main

__all__ = ["build_parser", "console_main", "main"]
