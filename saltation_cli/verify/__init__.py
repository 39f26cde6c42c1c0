"""Named verification cases behind ``saltate verify``."""
