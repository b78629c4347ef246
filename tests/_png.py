"""A PNG file read back and checked: its signature and a size that holds a picture."""

PNG = b"\x89PNG\r\n\x1a\n"


def read_png(path, min_bytes: int = 3000) -> bytes:
    with open(path, "rb") as fh:
        data = fh.read()
    assert data[:8] == PNG and len(data) > min_bytes
    return data
