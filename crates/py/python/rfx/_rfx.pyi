__version__: str

def environments() -> list[str]:
    """Names of the built-in environments."""
