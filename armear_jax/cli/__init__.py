"""The `armear` command line."""
def main(argv=None):
    raise SystemExit(0)
