"""What a zip archive (an FMU, an .ssp) must satisfy before anything is extracted from it."""

from pathlib import PurePosixPath

from .errors import BadSystemError


def check_entries(label, infos, limit: int, what: str) -> None:
    """No entry outside the extraction folder (absolute, ``..``, a drive), and at most ``limit``
    bytes uncompressed in all; ``label`` names the archive and ``what`` its kind in messages."""
    for info in infos:
        p = PurePosixPath(info.filename.replace("\\", "/"))
        if p.is_absolute() or ".." in p.parts or (p.parts and ":" in p.parts[0]):
            raise BadSystemError(f"{label}: entry {info.filename!r} escapes the {what}; refusing to extract")
    total = sum(i.file_size for i in infos)
    if total > limit:
        raise BadSystemError(f"{label}: its entries hold {total} bytes uncompressed, more than the "
                             f"limit of {limit} bytes; refusing to extract")
