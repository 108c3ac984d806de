"""The one guarded opener of every input raster (DEM, tiles, depth rasters, NetCDF inputs).

Inputs are untrusted (a colleague's workflow, a tile from a portal): every raster hazardmap
reads is opened by :func:`open_raster`, and only there. Before GDAL sees a path, the path
and, for a VRT, every source in its chain (nested VRTs, overviews, masks, warped sources)
are checked here in Python; GDAL itself then runs hardened for the whole process.

Guards, all before GDAL opens the file (exit code 3 for each; messages start with
``<what> <path>:``; :class:`~hazardmap.exceptions.InputDataError` unless marked ResourceError):

==================================  ==========================================================
refused input                       message
==================================  ==========================================================
URL or remote path:                 network sources are not read (source S); download the file
``http(s)://``, ``ftp://``,         first and point the workflow at the local copy
``s3://``, ``/vsicurl/``,
``/vsis3/``, ``/vsigs/``,
``/vsiaz/``, ``/vsiadls/``,
``/vsioss/``, ``/vsiswift/``,
``/vsihdfs/``, ``/vsiwebhdfs/``;
``WMS:``, ``WMTS:``, ``PG:``,
``EEDAI:``... strings; a
``<GDAL_WMS>``, ``<GDAL_WMTS>``,
WMS/WMTS/WCS capabilities or TMS
file; as the path or anywhere in a
VRT chain
other ``/vsi*/`` path               GDAL virtual file systems are not read (source S); extract
(``/vsizip/``, ``/vsimem/``...)     the file first ...
other GDAL connection string        GDAL connection strings are not read (source S); give the
(``MEM:::``, ``vrt://``...)         path of a local raster file
VRT band                            raw VRT bands (VRTRawRasterBand) are not read (they read
``subClass="VRTRawRasterBand"``     any file byte by byte); convert the raw file to a GeoTIFF
                                    first
HDF5/netCDF-4 dataset in external   HDF5/NetCDF datasets stored in external raw files are not
raw files                           read (source S; ...); re-write the file with its data
                                    inside (nccopy)
VRT Python pixel function          VRT pixel functions in Python are not run (...)
(``<PixelFunctionCode>``)
XML other than ``<VRTDataset>``,    <root> (or JSON) descriptions are not read (source S); ...
or JSON
VRT with DOCTYPE/ENTITY, bad XML,   VRT V has a DOCTYPE or ENTITY declaration ... / is not
a cycle, nesting > 8                valid XML ... / refers back to itself ... / VRTs nested
                                    more than 8 deep ...
VRT > 64 MiB or > 100000 sources    ResourceError: VRT V is N bytes ... / more than 100000 VRT
in the chain                        sources ...
VRT source missing, a directory,    VRT source S: file not found; check the VRT's paths / is a
not a regular file (FIFO, device,   directory / is not a regular file (real path)
/proc, /sys, /dev)
path missing, a directory,          file not found; check the path ... / is a directory ... /
special, unreadable                 is not a regular file ... / permission denied ...
not a raster of                     not a raster GDAL can read (...); give a GeoTIFF, ESRI
:data:`ALLOWED_DRIVERS`             ASCII grid ...
a side > 10 000 000 cells           ResourceError: header claims W x H cells, more than
                                    10000000 on a side ...
width*height > ``max_cells``        ResourceError: W x H = N cells exceeds the limit of M
                                    cells; crop ... coarsen ... or run chunked
0 bands, subdatasets (NetCDF/HDF5   holds several variables (subdatasets) and no single band:
variables)                          NETCDF:"x.nc":var, ...; give one of them as the path ...
                                    or extract it first (gdal_translate ...)
==================================  ==========================================================

GDAL configuration options set process-wide when this module is imported (GDAL reads them
from the environment each time, so lazy dask reads on other threads see them too) and again
inside a :class:`rasterio.Env` around each open (see :data:`HARDENED_GDAL_OPTIONS`; all are
documented GDAL options): ``GDAL_VRT_ENABLE_RAWRASTERBAND=NO``, ``GDAL_VRT_ENABLE_PYTHON=NO``,
``GDAL_HTTP_TIMEOUT=1``, ``GDAL_HTTP_CONNECTTIMEOUT=1``, ``GDAL_HTTP_MAX_RETRY=0``,
``CPL_VSIL_CURL_ALLOWED_EXTENSIONS`` (an extension no URL has), ``CPL_VSIL_CURL_USE_HEAD=NO``,
and ``GDAL_SKIP`` with the network drivers
(:data:`NETWORK_DRIVERS`; it takes effect only if no GDAL driver was registered before this
module was imported). Every open passes the allow-list :data:`ALLOWED_DRIVERS` to GDALOpenEx
(``rasterio.io.DatasetReader(path, driver=[...])``; ``rasterio.open`` takes one name only).
Measured with the rasterio wheel's GDAL 3.10: ``GDAL_SKIP`` and the HTTP/curl options stop
every request to a local listener even for a plain ``rasterio.open`` after this module is
imported, but ``GDAL_VRT_ENABLE_RAWRASTERBAND`` is only honoured at run time from GDAL 3.12
on: before, the check here is what refuses raw bands, so no raster may be opened around
:func:`open_raster`. ``GDAL_DISABLE_READDIR_ON_OPEN=EMPTY_DIR`` is deliberately *not*
set: on local files it hides the ``.aux.xml`` sidecars (category names, scale/offset,
nodata) and changes what is read; it only saves directory listings on remote files, which
are refused anyway. HDF5 external storage (a netCDF-4/HDF5 dataset whose bytes live in
another file) has no GDAL or HDF5 switch: it is found here by its object-header message.
"""

from __future__ import annotations

import functools
import mmap
import os
import re
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import rasterio
import rasterio.errors
from rasterio._err import CPLE_BaseError
from rasterio.io import DatasetReader

from hazardmap.exceptions import InputDataError, ResourceError
from hazardmap.kernels.cores import usable_threads

#: GDAL drivers that reach the network or read service/index descriptions; skipped. Only
#: drivers of the rasterio wheel's GDAL (3.10) are named: GDAL warns on unknown names.
NETWORK_DRIVERS = (
    "WMS", "WMTS", "WCS", "HTTP", "PLMOSAIC", "DAAS", "EEDA", "EEDAI", "STACIT", "STACTA",
    "GTI", "KMLSUPEROVERLAY",
)  # fmt: skip

#: The formats a DEM or depth raster comes in; GDAL may use no other driver for the path.
ALLOWED_DRIVERS = (
    "GTiff", "COG", "VRT", "AAIGrid", "GRASSASCIIGrid", "XYZ", "netCDF", "HDF5", "HDF5Image",
    "GPKG", "ENVI", "EHdr", "HFA", "SAGA", "USGSDEM", "DTED", "SRTMHGT", "GSAG", "GSBG",
    "GS7BG", "ISG", "ERS", "RST", "JP2OpenJPEG",
)  # fmt: skip

#: Set in the environment at import and in a rasterio.Env around every open.
HARDENED_GDAL_OPTIONS: dict[str, str] = {
    "GDAL_VRT_ENABLE_RAWRASTERBAND": "NO",
    "GDAL_VRT_ENABLE_PYTHON": "NO",
    "GDAL_HTTP_TIMEOUT": "1",
    "GDAL_HTTP_CONNECTTIMEOUT": "1",
    "GDAL_HTTP_MAX_RETRY": "0",
    "CPL_VSIL_CURL_ALLOWED_EXTENSIONS": ".hazardmap-no-network",
    "CPL_VSIL_CURL_USE_HEAD": "NO",
}

#: No side of an input raster has more cells than this (a header claiming more is absurd).
MAX_SIDE_CELLS = 10_000_000
#: Bounds on a VRT: file size, sources in the whole chain, nesting depth.
MAX_VRT_BYTES = 64 * 2**20
MAX_VRT_SOURCES = 100_000
MAX_VRT_DEPTH = 8
#: Bytes read to recognise a file's kind.
HEAD_BYTES = 4096

NETWORK_VSI = (
    "/vsicurl", "/vsis3", "/vsigs", "/vsiaz", "/vsiadls", "/vsioss", "/vsiswift",
    "/vsihdfs", "/vsiwebhdfs",
)  # fmt: skip
#: Connection-string / URL prefixes (lower case) that name a remote service.
NETWORK_PREFIXES = frozenset(
    "http https ftp ftps s3 gs gcs az azure abfs abfss adl oss swift hdfs webhdfs wms wmts "
    "wcs wfs pg postgresql eeda eedai daas plmosaic ngw ogcapi stacit stacta gti carto mysql "
    "mongodb mongodbv3 odbc mssql es csw tiledb".split()
)
#: Subdataset syntaxes of local files (``NETCDF:"x.nc":var``): their file is checked.
SUBDATASET_PREFIXES = frozenset({"netcdf", "hdf5", "gpkg"})
#: Root elements of XML files that describe a network service.
NETWORK_XML_ROOTS = frozenset(
    "GDAL_WMS GDAL_WMTS WMS_Capabilities WMT_MS_Capabilities Capabilities TileMap "
    "TileMapService Services WCS_GDAL GDAL_WCS WCS_Capabilities CoverageDescription kml "
    "GDALTileIndexDataset".split()
)
SPECIAL_FS = ("/proc", "/sys", "/dev")

_PREFIX = re.compile(r"^([A-Za-z][A-Za-z0-9+._-]+):")
#: A URL joined onto a directory (``/wf/dir/https:/host/x.tif``, from resolving a relative path).
_EMBEDDED_URL = re.compile(r"(?:^|/)(?:https?|ftps?|s3|gs|az):/", re.IGNORECASE)
_SUBDATASET = re.compile(r'^[A-Za-z0-9]+:(?:"([^"]+)"|([^":]+))(?::.*)?$')
_XML_ROOT = re.compile(rb"<\s*([A-Za-z_][\w.:-]*)")
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
#: Local heaps of an HDF5 file checked for external storage; a file with more is refused.
MAX_HDF5_HEAPS = 10_000
_FIX_NETWORK = "download the file first and point the workflow at the local copy"


def harden_gdal() -> None:
    """Set :data:`HARDENED_GDAL_OPTIONS` and ``GDAL_SKIP`` in this process's environment."""
    os.environ.update(HARDENED_GDAL_OPTIONS)
    skip = os.environ.get("GDAL_SKIP", "").split()
    os.environ["GDAL_SKIP"] = " ".join(dict.fromkeys([*skip, *NETWORK_DRIVERS]))


harden_gdal()


def _network(where: str, source: str) -> InputDataError:
    return InputDataError(
        f"{where}: network sources are not read (source {source}); {_FIX_NETWORK}"
    )


def _classify_name(name: str, where: str) -> str:
    """Refuse a remote or virtual name; return the local file a subdataset string names."""
    low = name.lower()
    if low.startswith(NETWORK_VSI) or "/vsicurl" in low or _EMBEDDED_URL.search(name):
        raise _network(where, name)
    if low.startswith("/vsi"):
        raise InputDataError(
            f"{where}: GDAL virtual file systems are not read (source {name}); extract the "
            "file first (unzip, gunzip, tar -x) and point the workflow at it"
        )
    match = _PREFIX.match(name)
    if match is None:
        return name
    prefix = match.group(1).lower()
    if prefix in NETWORK_PREFIXES or "+http" in prefix or "+ftp" in prefix:
        raise _network(where, name)
    if prefix in SUBDATASET_PREFIXES:
        sub = _SUBDATASET.match(name)
        if sub is not None:
            return sub.group(1) or sub.group(2)
    if Path(name).is_file():
        return name
    raise InputDataError(
        f"{where}: GDAL connection strings are not read (source {name}); give the path of "
        "a local raster file"
    )


def _check_local_file(path: Path, label: str, fix: str) -> None:
    """A missing, directory, unreadable or special file is refused."""
    if not path.exists():
        raise InputDataError(f"{label}: file not found; {fix}")
    if path.is_dir():
        raise InputDataError(f"{label}: is a directory; give the raster file inside it")
    real = os.path.realpath(path)
    special = any(real == fs or real.startswith(fs + "/") for fs in SPECIAL_FS)
    if special or not path.is_file():
        raise InputDataError(f"{label}: is not a regular file ({real}); give a raster file on disk")
    if not os.access(path, os.R_OK):
        raise InputDataError(
            f"{label}: permission denied; make the file readable (chmod +r) or copy it"
        )


def _file_kind(path: Path) -> tuple[str, str]:
    """("vrt" | "xml" | "json" | "other", root element) from the file's first bytes."""
    with open(path, "rb") as fh:
        head = fh.read(HEAD_BYTES)
    text = head.removeprefix(b"\xef\xbb\xbf").lstrip()
    if text.startswith((b"{", b"[")):
        return "json", ""
    if not text.startswith(b"<"):
        return "other", ""
    match = _XML_ROOT.search(text)
    if match is None:
        return "xml", ""
    root = match.group(1).decode("ascii", "replace")
    return ("vrt" if root == "VRTDataset" else "xml"), root


def _hdf5_base(path: Path) -> int | None:
    """Offset of the HDF5 superblock (0, 512, 1024, ... after a user block), or None."""
    with open(path, "rb") as fh:
        for offset in (0, 512, 1024, 2048, 4096):
            fh.seek(offset)
            if fh.read(8) == HDF5_SIGNATURE:
                return offset
    return None


def _hdf5_external_storage(path: Path, base: int) -> bool:
    """Whether an HDF5 (netCDF-4) file has an External File List message: a dataset whose
    bytes live in another file, e.g. /proc/self/environ (raw bytes, like VRTRawRasterBand).

    The message body (version 1, 3 reserved bytes, allocated and used slots, then the
    address of its local heap of file names) is found from the other end: every local heap
    ("HEAP") of the file, then every place its address is written after such a body. Data
    bytes that merely look like the message do not count. Fast (a few byte searches).
    """
    with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as buf:
        heap = buf.find(b"HEAP")
        for _ in range(MAX_HDF5_HEAPS):
            if heap < 0:
                return False
            address = (heap - base).to_bytes(8, "little", signed=True)
            at = buf.find(address, 8)
            while at >= 0:
                if _is_efl_body(buf[at - 8 : at]):
                    return True
                at = buf.find(address, at + 1)
            heap = buf.find(b"HEAP", heap + 4)
    return True  # more heaps than checked: refused rather than guessed


@functools.lru_cache(maxsize=256)
def _hdf5_cached(real: str, mtime_ns: int, size: int) -> bool:
    """:func:`_hdf5_external_storage`, once per file version (readers reopen files)."""
    base = _hdf5_base(Path(real))
    return base is not None and _hdf5_external_storage(Path(real), base)


def _is_efl_body(head: bytes) -> bool:
    """The 8 bytes before a heap address: body version 1, reserved, allocated >= used >= 1."""
    allocated = int.from_bytes(head[4:6], "little")
    used = int.from_bytes(head[6:8], "little")
    return head[:4] == b"\x01\x00\x00\x00" and 1 <= used <= allocated


def _check_kind(path: Path, where: str, source: str) -> str:
    """Refuse XML service descriptions, JSON and HDF5 external storage; return the kind."""
    base = _hdf5_base(path)
    stat = path.stat()
    if base is not None and _hdf5_cached(os.path.realpath(path), stat.st_mtime_ns, stat.st_size):
        raise InputDataError(
            f"{where}: HDF5/NetCDF datasets stored in external raw files are not read "
            f"(source {source}; they read any file byte by byte); re-write the file with its "
            "data inside (nccopy in.nc out.nc)"
        )
    kind, root = _file_kind(path)
    if kind == "xml" and root in NETWORK_XML_ROOTS:
        raise _network(where, f"{source}, a <{root}> service description")
    if kind in ("xml", "json"):
        desc = f"<{root}>" if root else kind.upper()
        raise InputDataError(
            f"{where}: {desc} descriptions are not read (source {source}); GDAL service "
            "and index descriptions can reach the network: give a GeoTIFF or a VRT of "
            "local files"
        )
    return kind


class _Walk:
    """State of one VRT chain walk: VRTs checked, VRTs on the current path, sources."""

    def __init__(self, where: str) -> None:
        self.where = where
        self.seen: set[str] = set()
        self.ancestors: list[str] = []
        self.sources = 0


def _parse_vrt(path: Path, where: str) -> ET.Element:
    size = path.stat().st_size
    if size > MAX_VRT_BYTES:
        raise ResourceError(
            f"{where}: VRT {path} is {size} bytes, more than the {MAX_VRT_BYTES} read; "
            "split the mosaic or convert it (gdal_translate in.vrt out.tif)"
        )
    data = path.read_bytes()
    if b"<!DOCTYPE" in data or b"<!ENTITY" in data:
        raise InputDataError(
            f"{where}: VRT {path} has a DOCTYPE or ENTITY declaration, which is not read; "
            "remove it (VRTs need none)"
        )
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        raise InputDataError(
            f"{where}: VRT {path} is not valid XML ({exc}); re-create it (gdalbuildvrt)"
        ) from exc
    if root.tag != "VRTDataset":
        raise InputDataError(
            f"{where}: {path} is <{root.tag}>, not a VRT (<VRTDataset>); give a GeoTIFF or "
            "a VRT of local files"
        )
    return root


def _sources(root: ET.Element, where: str) -> Iterator[tuple[str, bool]]:
    """(name, relative to the VRT) of every source; refuses raw bands and pixel code."""
    for el in root.iter():
        if el.tag == "VRTRasterBand" and el.get("subClass") == "VRTRawRasterBand":
            raise InputDataError(
                f"{where}: raw VRT bands (VRTRawRasterBand) are not read (they read any file "
                "byte by byte); convert the raw file to a GeoTIFF first (gdal_translate)"
            )
        if el.tag in ("PixelFunctionCode", "PixelFunctionLanguage"):
            raise InputDataError(
                f"{where}: VRT pixel functions in Python are not run (<{el.tag}>); compute "
                "the band first and give the result as a GeoTIFF"
            )
        if el.tag in ("SourceFilename", "SourceDataset"):
            yield (el.text or "").strip(), el.get("relativeToVRT", "0") == "1"


def _check_vrt(path: Path, walk: _Walk, depth: int) -> None:
    """Check every source of the VRT ``path``, recursing into nested VRTs."""
    key = os.path.realpath(path)
    if key in walk.ancestors:
        raise InputDataError(
            f"{walk.where}: VRT {path} refers back to itself (through "
            f"{' -> '.join(Path(a).name for a in walk.ancestors)}); fix the VRT's sources"
        )
    if key in walk.seen:
        return
    walk.seen.add(key)
    if depth > MAX_VRT_DEPTH:
        raise InputDataError(
            f"{walk.where}: VRTs nested more than {MAX_VRT_DEPTH} deep (at {path}) are not "
            "read; flatten the mosaic (gdalbuildvrt over the tiles)"
        )
    walk.ancestors.append(key)
    for name, relative in _sources(_parse_vrt(path, walk.where), walk.where):
        walk.sources += 1
        if walk.sources > MAX_VRT_SOURCES:
            raise ResourceError(
                f"{walk.where}: more than {MAX_VRT_SOURCES} VRT sources; build the mosaic "
                "from fewer, larger tiles"
            )
        local = _classify_name(name, walk.where)
        if not local:
            raise InputDataError(f"{walk.where}: VRT {path} has an empty SourceFilename")
        file = path.parent / local if relative else Path(local)
        _classify_name(str(file), walk.where)
        _check_local_file(file, f"{walk.where}: VRT source {name}", "check the VRT's paths")
        if _check_kind(file, walk.where, name) == "vrt":
            _check_vrt(file, walk, depth + 1)
    walk.ancestors.pop()


def check_source(path: Path | str, what: str) -> str:
    """Check ``path`` (and a VRT's whole source chain) before GDAL opens it.

    Returns:
        The name to give GDAL (the path, or the ``NETCDF:"x.nc":var`` string).

    Raises:
        InputDataError: any refusal of the module's table but the raster checks.
    """
    name = os.fspath(path)
    where = f"{what} {name}"
    local = _classify_name(name, where)
    if not local:
        raise InputDataError(f"{where}: empty path; give the raster file")
    file = Path(local)
    label = where if local == name else f"{where}: file {local}"
    _check_local_file(file, label, "check the path in the workflow")
    if _check_kind(file, where, name) == "vrt":
        _check_vrt(file, _Walk(where), 1)
    return name


def check_size(ds: DatasetReader, where: str, max_cells: int | None = None) -> None:
    """Refuse absurd headers and rasters beyond ``max_cells`` cells (ResourceError)."""
    width, height = int(ds.width), int(ds.height)
    if max(width, height) > MAX_SIDE_CELLS:
        raise ResourceError(
            f"{where}: header claims {width} x {height} cells, more than {MAX_SIDE_CELLS} "
            "on a side; the file is corrupt or hostile: re-export or re-download it"
        )
    if max_cells is not None and width * height > max_cells:
        raise ResourceError(
            f"{where}: {width} x {height} = {width * height} cells exceeds the limit of "
            f"{max_cells} cells; crop it (gdal_translate -projwin ...) or coarsen it "
            "(gdalwarp -tr ...), or run chunked"
        )


def _subdataset_index(key: str) -> int:
    digits = "".join(ch for ch in key if ch.isdigit())
    return int(digits) if digits else 0


def check_bands(ds: DatasetReader, where: str) -> None:
    """Refuse a file with no band: name its subdatasets and how to pick one."""
    if ds.count > 0:
        return
    tags = ds.tags(ns="SUBDATASETS")  # GDAL's own names; ds.subdatasets rewrites them
    subs = [tags[key] for key in sorted(tags, key=_subdataset_index) if key.endswith("_NAME")]
    if not subs:
        raise InputDataError(f"{where}: has no raster band; give a raster with one band")
    shown = ", ".join(subs[:10]) + (f", ... ({len(subs)} in all)" if len(subs) > 10 else "")
    raise InputDataError(
        f"{where}: holds several variables (subdatasets) and no single band: {shown}; give "
        f"one of them as the path (path = '{subs[0]}') or extract it first "
        f"(gdal_translate '{subs[0]}' out.tif)"
    )


def open_raster(path: Path | str, what: str, max_cells: int | None = None) -> DatasetReader:
    """Open ``path`` for reading after every guard of the module's table.

    Args:
        path: the file the user named (or a ``NETCDF:"x.nc":var`` subdataset string).
        what: how messages name it ("DEM", "depth raster", "DEM tile").
        max_cells: refuse a raster with more cells (ResourceError); None: no limit but the
            absurd-header bound :data:`MAX_SIDE_CELLS`.

    Raises:
        InputDataError: refused path or source, or not a raster of an allowed driver.
        ResourceError: the raster exceeds ``max_cells`` or its header is absurd.
    """
    name = check_source(path, what)
    where = f"{what} {name}"
    try:
        env = rasterio.Env(**HARDENED_GDAL_OPTIONS, GDAL_NUM_THREADS=str(usable_threads()))
        with env, warnings.catch_warnings(record=True) as caught:  # (threads: decode, issue 13)
            warnings.simplefilter("always", rasterio.errors.NotGeoreferencedWarning)
            ds = DatasetReader(name, driver=list(ALLOWED_DRIVERS))
    except (rasterio.errors.RasterioError, CPLE_BaseError) as exc:
        raise InputDataError(
            f"{where}: not a raster GDAL can read ({exc}); give a GeoTIFF, ESRI ASCII "
            "grid or another GDAL raster (or the file is truncated: re-export or re-download it)"
        ) from exc
    try:
        check_size(ds, where, max_cells)
        check_bands(ds, where)
    except InputDataError:
        ds.close()
        raise
    for warning in caught:  # a band-less container is refused above, without the warning
        warnings.warn(warning.message, warning.category, stacklevel=2)
    return ds
