"""Summary of the held-out pose study (placeholder replaced below)."""


def summarise(out) -> str:
    return str(out)
