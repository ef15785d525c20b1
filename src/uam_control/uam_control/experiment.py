"""experiment CONFIG --out DIR: placeholder until the experiment issue lands."""
import argparse
import sys


def main(args=None):
    parser = argparse.ArgumentParser(prog="experiment",
                                     description="Run one uam experiment end to end.")
    parser.add_argument("config", help="config/experiments/NAME.yaml")
    parser.add_argument("--out", required=True, help="output directory")
    parser.parse_args(args)
    print("experiment runner: not implemented yet", file=sys.stderr)
    sys.exit(2)
