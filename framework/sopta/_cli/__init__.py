"""The command line: argparse, dispatch and the verbs."""
