"""An FMU file, loaded once: read within a bound, checked, described and extracted.

:class:`FmuFile` is what everything that needs an FMU takes (validation, parameter types, the
slaves): the model description (fmpy's), the variables by name, the parameter types, whether
the FMU declares step invariance, and the extraction folder. :class:`FmuLibrary` loads each
file of a process once and hands out the same :class:`FmuFile` again while the file is
unchanged: one read of the archive, one CRC pass, two parses of ``modelDescription.xml`` (the
vendor annotation here, fmpy's reader on the extracted copy).
"""

import hashlib
import os
import re
import shutil
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from ..errors import BadSystemError, ScratchSpaceError
from ..files import check_archive
from ..scratch import OWNER_FILE, fill, make_folder, remove_folder

#: At most this many bytes (the file, and its entries uncompressed) are read from one FMU.
MAX_FMU_BYTES = 1 << 30
#: The vendor annotation by which an FMU declares that one long step equals many short ones:
#: ``<VendorAnnotations><Tool name="triwheel"><StepInvariant/></Tool></VendorAnnotations>``.
STEP_INVARIANT_ANNOTATION = "VendorAnnotations/Tool[@name='triwheel']/StepInvariant"
_GUID = re.compile(rb"\{?[0-9a-fA-F]{8}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{12}\}?")
_COPY_CHUNK = 1 << 20


class ImporterHooks:
    """What an importer does for FMUs of one exporting tool beyond FMI 2.0 (none by default).

    The application gives :class:`FmuLibrary` a function that picks the hooks of each FMU.
    """

    #: Call the FMU's functions with the GIL held: the FMU runs Python in this interpreter and
    #: would take the GIL back at once (ctypes.PyDLL instead of ctypes.CDLL).
    keep_gil = False

    def message(self, text: str) -> str:
        """An FMU's logged error message as the text of the error that reports it."""
        return text.strip()

    def freed(self, dll: Any, folder: str) -> None:
        """Called after fmi2FreeInstance of the instance whose library ``dll`` (a ctypes handle,
        still loaded) was extracted into ``folder``."""

    def checks_guid(self, folder: str, binary: str) -> bool:
        """True if the FMU extracted into ``folder`` checks the GUID itself at fmi2Instantiate
        (``binary``: its library for this platform, relative to ``folder``)."""
        return False


NO_HOOKS = ImporterHooks()


@dataclass(frozen=True)
class FmuFile:
    """One FMU file as loaded by :class:`FmuLibrary` (see the module docstring)."""

    path: Path                      # the file as the system names it
    digest: str                     # SHA-256 of its bytes
    md: Any                         # fmpy's ModelDescription
    step_invariant: bool
    folder: str                     # the extraction, removed at exit
    hooks: ImporterHooks = NO_HOOKS
    variables: dict[str, Any] = field(init=False, repr=False, compare=False)
    input_names: tuple[str, ...] = field(init=False, repr=False, compare=False)
    output_names: tuple[str, ...] = field(init=False, repr=False, compare=False)
    #: {output: the inputs it depends on directly}; None where the FMU declares no dependencies
    #: attribute (the output may depend on every input, FMI 2.0)
    dependencies: dict[str, tuple[str, ...] | None] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        variables = self.md.modelVariables
        object.__setattr__(self, "variables", {v.name: v for v in variables})
        object.__setattr__(self, "input_names", tuple(v.name for v in variables if v.causality == "input"))
        object.__setattr__(self, "output_names", tuple(v.name for v in variables if v.causality == "output"))
        object.__setattr__(self, "dependencies", {
            u.variable.name: None if u.dependencies is None else tuple(d.name for d in u.dependencies)
            for u in self.md.outputs})

    def unit(self, name: str) -> str | None:
        """The unit of variable ``name`` (its own, else its declared type's); None if it has none."""
        v = self.variables[name]
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None)
        return str(unit) if unit else None

    @property
    def model_identifier(self) -> str:
        identifier: str = self.md.coSimulation.modelIdentifier
        return identifier

    def parameter_types(self) -> dict[str, str]:
        """{parameter: FMI type name} of the FMU's parameters, in model-description order."""
        return {v.name: v.type for v in self.md.modelVariables if v.causality == "parameter"}

    def guid_note(self) -> str:
        """'' if this platform's binary states the model description's GUID; else why the GUID could
        not be checked. Raises if the binary states GUIDs and none is the model description's.

        Cheap: the binary is searched for GUID-shaped strings (a C FMU compiles its GUID in; a
        generic binary that loads the model at run time states none)."""
        from fmpy import platform, sharedLibraryExtension
        name = f"binaries/{platform}/{self.model_identifier}{sharedLibraryExtension}"
        if self.hooks.checks_guid(self.folder, name):
            return ""
        try:
            binary = Path(self.folder, name).read_bytes()
        except OSError:
            return f"no binary {name} to check the GUID against"
        stated = {m.strip(b"{}").lower() for m in _GUID.findall(binary)}
        if not stated:
            return f"the GUID is not checked: {name} states none (its GUID is in modelDescription.xml only)"
        if self.md.guid.strip("{}").lower().encode() not in stated:
            raise BadSystemError(f"{self.path}: modelDescription.xml has GUID {self.md.guid}, but {name} expects "
                                 f"{', '.join(sorted(g.decode() for g in stated))}: the binary is of another build")
        return ""

    def instance_folder(self, name: str) -> str:
        """A folder of the FMU for one instance: its own copy of ``binaries`` (an exporter may keep
        static state per loaded library, so each instance loads its own file) and links to the rest of the
        shared extraction; a full copy where links cannot be made."""
        prefix = f"triwheel_{_safe(name)}_"
        folder = make_folder(prefix)

        def link_or_copy() -> None:
            for entry in os.listdir(self.folder):
                if entry == OWNER_FILE:                 # the shared folder's own, not the FMU's
                    continue
                src, dst = os.path.join(self.folder, entry), os.path.join(folder, entry)
                if entry == "binaries":
                    shutil.copytree(src, dst)
                else:
                    os.symlink(src, dst, target_is_directory=os.path.isdir(src))
        try:
            fill(folder, link_or_copy, f"an instance of {name}")
        except ScratchSpaceError:
            if os.name != "nt":
                raise
            folder = make_folder(prefix)            # e.g. Windows without the symlink privilege: a full copy
            fill(folder, lambda: shutil.copytree(self.folder, folder, dirs_exist_ok=True), f"an instance of {name}")
        return folder


def _safe(name: str) -> str:
    """A component name as a portable file name part (letters, digits, _ and -)."""
    return re.sub(r"[^A-Za-z0-9_-]", "_", name)[:40]


def _copy_bounded(src: Path, dst: str, limit: int) -> str:
    """Copy ``src`` to ``dst`` (at most ``limit`` bytes); the SHA-256 of what was copied."""
    h = hashlib.sha256()
    size = 0
    with open(src, "rb") as fin, open(dst, "wb") as fout:
        while chunk := fin.read(_COPY_CHUNK):
            size += len(chunk)
            if size > limit:
                raise BadSystemError(f"{src}: the FMU is larger than the limit of {limit} bytes")
            h.update(chunk)
            fout.write(chunk)
    return h.hexdigest()


def fill_from_archive(archive: str, folder: str, label: object) -> bytes:
    """Extract an FMU archive into ``folder`` (every entry read once, its CRC checked) and remove the
    archive; the bytes of its modelDescription.xml."""
    try:
        with zipfile.ZipFile(archive) as zf:
            try:
                xml: bytes = zf.read("modelDescription.xml")
            except KeyError:
                raise BadSystemError(f"{label}: the FMU has no modelDescription.xml") from None
            others = [i for i in zf.infolist() if i.filename != "modelDescription.xml"]
            fill(folder, lambda: zf.extractall(folder, others), f"the contents of {Path(str(label)).name}")
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError) as exc:
        raise BadSystemError(f"{label}: damaged FMU archive ({type(exc).__name__}: {exc})") from None
    fill(folder, lambda: Path(folder, "modelDescription.xml").write_bytes(xml),
         f"the contents of {Path(str(label)).name}")
    os.unlink(archive)
    return xml


def _describe(folder: str, root: ET.Element, label: object) -> Any:
    """fmpy's model description of an extracted FMU, checked: FMI 2.0, co-simulation."""
    from fmpy import read_model_description
    version = root.get("fmiVersion")
    if version != "2.0":
        raise BadSystemError(f"{label}: FMI version {version} is not supported (expected 2.0)")
    try:
        md = read_model_description(folder, validate=False)
    except Exception as exc:  # noqa: BLE001 - fmpy raises many kinds for a broken modelDescription.xml
        raise BadSystemError(f"{label}: cannot read modelDescription.xml ({exc})") from None
    if md.coSimulation is None:
        raise BadSystemError(f"{label}: not a co-simulation FMU (model exchange only)")
    return md


class FmuLibrary:
    """The FMU files of a process, each loaded once and shared while the file is unchanged.

    ``hooks``: a function of an FMU's model description giving the :class:`ImporterHooks` its
    slaves use, or None for none (the default for every FMU).
    """

    def __init__(self, hooks: Callable[[Any], Any] | None = None):
        self._hooks = hooks or (lambda md: None)
        self._by_stat: dict[tuple[str, int, int, int], FmuFile] = {}
        self._by_digest: dict[str, FmuFile] = {}

    def load(self, path: str | os.PathLike[str]) -> FmuFile:
        """The FMU at ``path``: read (within :data:`MAX_FMU_BYTES`), checked and extracted, or the
        one loaded before from the same unchanged file or the same bytes."""
        path = Path(path)
        try:
            st = path.stat()
        except OSError:
            raise BadSystemError(f"{path}: FMU file not found") from None
        if not path.is_file():
            raise BadSystemError(f"{path}: not an FMU file")
        key = (str(path.resolve()), st.st_ino, st.st_size, st.st_mtime_ns)
        known = self._by_stat.get(key)
        if known is not None and os.path.isdir(known.folder):
            return known
        if st.st_size > MAX_FMU_BYTES:
            raise BadSystemError(f"{path}: the FMU is {st.st_size} bytes, more than the limit of "
                                 f"{MAX_FMU_BYTES} bytes")
        folder = make_folder("triwheel_fmu_")
        copy = os.path.join(folder, "archive.fmu")
        try:
            digest = ""

            def take_copy() -> None:
                nonlocal digest
                digest = _copy_bounded(path, copy, MAX_FMU_BYTES)
            # the checks and the extraction work on a private copy: a file replaced meanwhile (a
            # rebuild) cannot mix two versions
            fill(folder, take_copy, f"a copy of {path.name}")
            same = self._by_digest.get(digest)
            if same is not None and os.path.isdir(same.folder):
                remove_folder(folder)
                self._by_stat[key] = same
                return same
            # the entries' checks without reading them; the one read of every entry is the extraction,
            # which checks each CRC as it goes (a damaged entry fails it)
            check_archive(copy, path, MAX_FMU_BYTES, "FMU", crc=False)
            xml = fill_from_archive(copy, folder, path)
            try:
                root = ET.fromstring(xml)
            except ET.ParseError as exc:
                raise BadSystemError(f"{path}: cannot read modelDescription.xml ({exc})") from None
            md = _describe(folder, root, path)
            invariant = root.find(STEP_INVARIANT_ANNOTATION) is not None
        except BaseException:
            remove_folder(folder)
            raise
        loaded = FmuFile(path, digest, md, invariant, folder, self._hooks(md) or NO_HOOKS)
        loaded.guid_note()                      # raises if the binary is of another build
        self._by_stat[key] = self._by_digest[digest] = loaded
        return loaded
